//! One FMU instance: the case, its solver, the values of its variables and the FMI state.
//!
//! This is the adapter between FMI calls and the solver: it maps value references to solver
//! operations (set a wall temperature, set a heat source, advance, read monitors) and keeps
//! the step-averaged outputs. The state machine check happens in `exports` before any method
//! here runs; methods return `Err` with the status and message to report.

use std::cell::RefCell;
use std::ffi::{CStr, CString};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::model_description::{guid, LOG_CATEGORIES};
use super::state::State;
use super::surface_maps::SurfaceMaps;
use super::types::*;
use super::variables::{variables, Causality, Property, Role, Variable};
use crate::case::Case;
use crate::limits;
use crate::solver::{Snapshot, Solver};
use crate::Num;

/// A failed call: the status to return and the message to log.
#[derive(Debug, Clone, PartialEq)]
pub struct CallError {
    pub status: fmi2Status,
    pub message: String,
    /// Whether the instance itself is broken (moves to the Error state) rather than the call
    /// having been refused before it changed anything.
    pub breaks_instance: bool,
}

impl CallError {
    /// A refused call: bad arguments; nothing was changed.
    pub fn refused(message: impl Into<String>) -> Self {
        CallError {
            status: fmi2Status::fmi2Error,
            message: message.into(),
            breaks_instance: false,
        }
    }

    /// The model failed while carrying out the call.
    pub fn failed(message: impl Into<String>) -> Self {
        CallError {
            status: fmi2Status::fmi2Error,
            message: message.into(),
            breaks_instance: true,
        }
    }
}

pub type CallResult<T = ()> = Result<T, CallError>;

/// Sends messages to the importer's logger, formatted in Rust and passed through `"%s"`.
pub struct Logger {
    callback: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    on: bool,
    categories: [bool; LOG_CATEGORIES.len()],
    /// Messages held while a call runs on the library's worker threads (see [`Logger::hold`]).
    held: RefCell<Option<Vec<(fmi2Status, CString, CString)>>>,
}

fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).expect("NULs were replaced")
}

impl Logger {
    pub fn new(functions: &fmi2CallbackFunctions, name: &str, on: bool) -> Self {
        Logger {
            callback: functions.logger,
            environment: functions.component_environment,
            instance_name: c_string(name),
            on,
            categories: [true; LOG_CATEGORIES.len()],
            held: RefCell::new(None),
        }
    }

    /// Holds messages from now until [`Logger::flush`] instead of sending them. A call runs on
    /// the library's own worker threads (`crate::threads`), and an importer may expect its
    /// logger to be called only on the thread that made the call.
    pub fn hold(&self) {
        *self.held.borrow_mut() = Some(Vec::new());
    }

    /// Sends the messages held since [`Logger::hold`], in order, and logs directly again.
    pub fn flush(&self) {
        let held = self.held.borrow_mut().take();
        for (status, category, message) in held.into_iter().flatten() {
            self.send(status, &category, &message);
        }
    }

    fn category_index(name: &str) -> Option<usize> {
        LOG_CATEGORIES.iter().position(|(c, _)| *c == name)
    }

    pub fn set(&mut self, on: bool, categories: &[String]) -> CallResult {
        if categories.is_empty() {
            self.on = on;
            self.categories = [on; LOG_CATEGORIES.len()];
            return Ok(());
        }
        for c in categories {
            let i = Self::category_index(c).ok_or_else(|| {
                CallError::refused(format!(
                    "unknown log category {c:?}; known: {}",
                    LOG_CATEGORIES.map(|c| c.0).join(", ")
                ))
            })?;
            self.categories[i] = on;
        }
        if on {
            self.on = true;
        }
        Ok(())
    }

    /// Logs `message` under `category`; warnings, errors and fatal errors are always logged.
    pub fn log(&self, status: fmi2Status, category: &str, message: &str) {
        if self.callback.is_none() {
            return;
        }
        // Warnings and errors are always logged: the status alone does not say what failed.
        let always = status >= fmi2Status::fmi2Warning;
        let enabled = self.on && Self::category_index(category).is_some_and(|i| self.categories[i]);
        if !(always || enabled) {
            return;
        }
        let category = c_string(category);
        let message = c_string(message);
        if let Some(held) = self.held.borrow_mut().as_mut() {
            held.push((status, category, message));
            return;
        }
        self.send(status, &category, &message);
    }

    fn send(&self, status: fmi2Status, category: &CStr, message: &CStr) {
        let Some(cb) = self.callback else { return };
        // SAFETY: the importer gave us this callback for exactly this use; every string is a
        // valid NUL-terminated C string that outlives the call, and the format is "%s".
        unsafe {
            cb(
                self.environment,
                self.instance_name.as_ptr(),
                status,
                category.as_ptr(),
                c"%s".as_ptr(),
                message.as_ptr(),
            )
        };
    }
}

/// Phase properties that are FMI parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    pub temp_0: f64,
    pub heat_cap: f64,
    pub heat_cond: f64,
}

impl Material {
    fn of_case(case: &Case) -> Vec<Material> {
        case.phases
            .iter()
            .map(|p| Material {
                temp_0: p.temp_0,
                heat_cap: p.heat_cap,
                heat_cond: p.heat_cond,
            })
            .collect()
    }
}

/// Everything an FMU state holds: restoring it continues bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FmuState {
    /// The model's GUID: a state is set only into an instance of the model it came from.
    pub guid: String,
    pub state: State,
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub materials: Vec<Material>,
    /// Input values by value reference (NaN where the variable is not an input or not set).
    pub inputs: Vec<f64>,
    pub outputs: Vec<f64>,
    pub solver: Option<Snapshot>,
    /// The surface maps' due times and counts (`None` while none are written).
    pub maps: Option<super::surface_maps::MapsState>,
}

/// Cumulative energies at the start of a communication step, for step-averaged flows.
struct Energies {
    walls: Vec<f64>,
    external: Vec<f64>,
    holds: Vec<f64>,
    inlets: Vec<crate::solver::InletFlow>,
    outlets: Vec<crate::solver::OutletFlow>,
}

pub struct Instance {
    pub name: String,
    pub guid: String,
    pub logger: Logger,
    pub state: State,
    base_case: Case,
    variables: Vec<Variable>,
    materials: Vec<Material>,
    /// Materials the current solver was built with.
    built_with: Vec<Material>,
    inputs: Vec<f64>,
    outputs: Vec<f64>,
    solver: Option<Solver>,
    /// The solver's state right after it was built, for a cheap fmi2Reset.
    initial: Option<Snapshot>,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
    /// The `surface_output_dir` parameter and its writer (cases with surface outputs).
    maps: Option<SurfaceMaps>,
}

/// Turns an FMI resource location (a `file:` URI) into the resources folder (see
/// [`super::location`]).
pub use super::location::resource_dir;

impl Instance {
    /// Loads the case from the FMU's resources and checks it is the one the GUID names.
    pub fn new(
        name: &str,
        guid_expected: &str,
        resources: &Path,
        logger: Logger,
    ) -> Result<Self, (Logger, String)> {
        let path = resources.join("case.toml");
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) => {
                return Err((
                    logger,
                    format!("cannot read the case {}: {e}", path.display()),
                ))
            }
        };
        let actual = guid(&text);
        if actual != guid_expected {
            return Err((
                logger,
                format!("GUID mismatch: the importer expects {guid_expected}, the case in {} gives {actual} (the FMU's files do not belong together)", path.display()),
            ));
        }
        // Files the case names must lie in the FMU's own resources folder.
        let case = match Case::from_toml_confined(&text, &path.display().to_string(), resources) {
            Ok(c) => c,
            Err(e) => return Err((logger, format!("invalid case: {e}"))),
        };
        if !case.simulation.energy_transport {
            return Err((
                logger,
                "the case has energy_transport = false; every FMU variable is thermal".into(),
            ));
        }
        // A case too big for its budget is refused here, before anything is allocated.
        if let Err(e) = crate::geometry::check_budget(&case) {
            return Err((logger, e.to_string()));
        }
        let variables = variables(&case);
        let materials = Material::of_case(&case);
        let n = variables.len();
        let mut inst = Instance {
            name: name.to_string(),
            guid: actual,
            logger,
            state: State::Instantiated,
            start_time: case.simulation.start_time,
            stop_time: None,
            time: case.simulation.start_time,
            base_case: case,
            variables,
            built_with: Vec::new(),
            materials,
            inputs: vec![f64::NAN; n],
            outputs: vec![0.0; n],
            solver: None,
            initial: None,
            maps: None,
        };
        inst.maps = SurfaceMaps::of_case(&inst.base_case, n as u32);
        inst.reset();
        Ok(inst)
    }

    /// Back to the state right after instantiation.
    pub fn reset(&mut self) {
        self.state = State::Instantiated;
        if let Some(m) = &mut self.maps {
            m.stop();
        }
        self.materials = Material::of_case(&self.base_case);
        for v in &self.variables {
            self.inputs[v.vr as usize] = match (v.causality, v.role) {
                (Causality::Input, Role::WallHeatIn(_) | Role::WallGExt(_)) => 0.0,
                (Causality::Input, Role::WallTExt(p)) => self.base_case.phases[p].temp_0,
                (Causality::Parameter, Role::ThermalAcceleration) => {
                    v.start.expect("the parameter starts from the case")
                }
                (
                    Causality::Input,
                    Role::WallRpm(_)
                    | Role::Gravity(_)
                    | Role::HoldT(_)
                    | Role::InletMdot(_)
                    | Role::InletT(_),
                ) => v.start.expect("operating-point inputs start from the case"),
                _ => f64::NAN, // wall temperatures follow temp_0 until set
            };
        }
        self.outputs.iter_mut().for_each(|o| *o = 0.0);
        self.start_time = self.base_case.simulation.start_time;
        self.stop_time = None;
        self.time = self.start_time;
        // A solver built with the same materials and start is rewound instead of rebuilt.
        let rewound = match (self.solver.take(), &self.initial) {
            (Some(mut solver), Some(initial))
                if self.built_with == self.materials
                    && solver.thermal_acceleration() == self.thermal_acceleration()
                    && solver.case().simulation.start_time == self.start_time =>
            {
                let ok = solver.restore(initial).is_ok() && self.apply_inputs(&mut solver).is_ok();
                ok.then_some(solver)
            }
            _ => None,
        };
        self.solver = rewound;
        if self.solver.is_some() && self.refresh_outputs(None).is_err() {
            self.solver = None; // rebuilt when next needed
        }
    }

    pub fn log(&self, status: fmi2Status, category: &str, message: &str) {
        self.logger.log(status, category, message);
    }

    fn variable(&self, vr: fmi2ValueReference) -> CallResult<&Variable> {
        self.variables.get(vr as usize).ok_or_else(|| {
            CallError::refused(format!(
                "unknown value reference {vr} (this FMU's value references are 0 to {})",
                self.variables.len().saturating_sub(1)
            ))
        })
    }

    /// The case with the current parameter values applied.
    fn case_now(&self) -> Case {
        let mut case = self.base_case.clone();
        let base = &self.base_case.simulation;
        case.simulation.start_time = self.start_time;
        // The run ends at the stop time; without one, it lasts as long as the case's own
        // (whatever the start: a start past the case's end_time is no negative duration).
        case.simulation.end_time = match self.stop_time {
            Some(stop) => stop,
            None => self.start_time + (base.end_time - base.start_time),
        };
        for (p, m) in case.phases.iter_mut().zip(&self.materials) {
            p.temp_0 = m.temp_0;
            p.heat_cap = m.heat_cap;
            p.heat_cond = m.heat_cond;
        }
        if let Some(f) = &mut case.simulation.fluid {
            f.thermal_acceleration = self.thermal_acceleration();
        }
        // Regions without their own initial temperature take the phase's temp_0 at generation.
        case
    }

    /// The thermal acceleration as the parameter has it (1 for a case at rest, which has no
    /// such parameter). It is kept with the inputs, by its value reference.
    fn thermal_acceleration(&self) -> f64 {
        self.variables
            .iter()
            .find(|v| v.role == Role::ThermalAcceleration)
            .map_or(1.0, |v| self.inputs[v.vr as usize])
    }

    /// The solver, (re)built when parameters changed since it was built.
    fn solver(&mut self) -> CallResult<&mut Solver> {
        if self.solver.is_none()
            || self.built_with != self.materials
            || self
                .solver
                .as_ref()
                .is_some_and(|s| s.thermal_acceleration() != self.thermal_acceleration())
        {
            let case = self.case_now();
            let mut solver = Solver::new(case)
                .map_err(|e| CallError::failed(format!("cannot set up the case: {e}")))?;
            let info = solver.setup_info();
            self.log(
                fmi2Status::fmi2OK,
                "logSolver",
                &format!(
                    "set up {} particles, {} pairs, stable step {:.6e} s",
                    solver.particles().len(),
                    info.pairs,
                    info.dt
                ),
            );
            if let Some(ts) = solver.time_scales() {
                let s = solver.thermal_acceleration();
                if let Some(w) = ts.warning(s) {
                    self.log(fmi2Status::fmi2Warning, "logStatusWarning", &w);
                } else if s != 1.0 {
                    self.log(
                        fmi2Status::fmi2OK,
                        "logSolver",
                        &format!(
                            "thermal acceleration S = {}, within the quasi-steady limit {:.3} ({})",
                            Num(s),
                            ts.max_acceleration,
                            ts.basis.describe(ts.flow)
                        ),
                    );
                }
            }
            self.initial = Some(solver.snapshot());
            self.apply_inputs(&mut solver)?;
            self.built_with = self.materials.clone();
            self.solver = Some(solver);
            self.refresh_outputs(None)?;
        }
        Ok(self.solver.as_mut().expect("built above"))
    }

    fn wall_temperature_input(&self, vr: usize, phase: usize) -> f64 {
        let v = self.inputs[vr];
        if v.is_nan() {
            self.materials[phase].temp_0
        } else {
            v
        }
    }

    fn apply_inputs(&self, solver: &mut Solver) -> CallResult {
        for v in self
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Input)
        {
            let r = match v.role {
                // A rebuilt solver starts at the speed set, without a ramp.
                Role::WallRpm(p) => {
                    let name = &self.base_case.phases[p].name;
                    solver.set_rotation_speed(name, self.inputs[v.vr as usize], 0.0)
                }
                Role::Gravity(_) => solver.set_gravity(self.gravity_input()),
                Role::HoldT(k) => {
                    let name = &self.base_case.temperature_regions[k].name;
                    solver.set_hold_temperature(name, self.inputs[v.vr as usize])
                }
                Role::InletMdot(k) => {
                    let name = &self.base_case.inlets[k].name;
                    solver.set_inlet_flow(name, self.inputs[v.vr as usize])
                }
                Role::InletT(k) => {
                    let name = &self.base_case.inlets[k].name;
                    solver.set_inlet_temperature(name, self.inputs[v.vr as usize])
                }
                _ => Ok(()),
            };
            r.map_err(|e| CallError::failed(e.to_string()))?;
            let name = &self.base_case.phases[match v.role {
                Role::WallT(p) | Role::WallHeatIn(p) | Role::WallTExt(p) | Role::WallGExt(p) => p,
                Role::WallRpm(_)
                | Role::Gravity(_)
                | Role::HoldT(_)
                | Role::InletMdot(_)
                | Role::InletT(_) => continue,
                _ => unreachable!("only walls and the operating point have inputs"),
            }]
            .name;
            let r = match v.role {
                Role::WallT(p) => {
                    solver.set_wall_temperature(name, self.wall_temperature_input(v.vr as usize, p))
                }
                Role::WallHeatIn(_) => solver.set_heat_source(name, self.inputs[v.vr as usize]),
                Role::WallTExt(p) => {
                    let (t, g) = self.external_inputs(p);
                    solver.set_external(name, t, g)
                }
                _ => Ok(()),
            };
            r.map_err(|e| CallError::failed(e.to_string()))?;
        }
        Ok(())
    }

    /// The body-force inputs (the case's gravity on axes it has none for).
    fn gravity_input(&self) -> [f64; 3] {
        let mut g = self
            .base_case
            .simulation
            .fluid
            .as_ref()
            .map_or([0.0; 3], |f| f.gravity);
        for v in &self.variables {
            if let Role::Gravity(a) = v.role {
                g[a] = self.inputs[v.vr as usize];
            }
        }
        g
    }

    /// The Robin inputs (T_ext, G_ext) of wall phase `p`.
    fn external_inputs(&self, p: usize) -> (f64, f64) {
        let of = |role: Role| {
            self.variables
                .iter()
                .find(|v| v.role == role)
                .map(|v| self.inputs[v.vr as usize])
                .expect("a Robin wall has both inputs")
        };
        (of(Role::WallTExt(p)), of(Role::WallGExt(p)))
    }

    /// Recomputes every output from the solver. `step`: wall and external energies before the
    /// last communication step and its length, for step-averaged heat flows. An output that is not
    /// a finite number fails the call (naming it) and leaves the previous outputs in place:
    /// no importer ever reads inf or NaN from this FMU.
    fn refresh_outputs(&mut self, step: Option<(&Energies, f64)>) -> CallResult {
        let Some(solver) = &self.solver else {
            return Ok(());
        };
        let mut outputs = self.outputs.clone();
        let m = solver.monitors();
        let wall_index = |phase: usize| {
            m.walls
                .iter()
                .position(|w| w.name == self.base_case.phases[phase].name)
                .expect("every wall phase has a monitor")
        };
        let fluid_index = |phase: usize| {
            m.fluids
                .iter()
                .position(|f| f.name == self.base_case.phases[phase].name)
                .expect("every fluid phase has a monitor")
        };
        let finite_or = |v: f64, fallback: f64| if v.is_finite() { v } else { fallback };
        // A cumulative total `now` over the last step, per second (0 before any step): what a
        // system side integrating the output over the step receives exactly.
        let per_step = |now: f64, then: &dyn Fn(&Energies) -> f64| {
            step.map_or(0.0, |(before, h)| (now - then(before)) / h)
        };
        for v in &self.variables {
            let value = match v.role {
                Role::WallT(p) if v.causality == Causality::Output => m.walls[wall_index(p)].t_mean,
                Role::WallT(_)
                | Role::WallHeatIn(_)
                | Role::WallTExt(_)
                | Role::WallGExt(_)
                | Role::WallRpm(_)
                | Role::Gravity(_)
                | Role::HoldT(_)
                | Role::InletMdot(_)
                | Role::InletT(_)
                | Role::Param(..)
                | Role::ThermalAcceleration => continue,
                // In physical time (with thermal acceleration, the through-flow S times).
                Role::InletDelivered(k) => {
                    per_step(solver.inlet_flows()[k].mass, &|b| b.inlets[k].mass)
                }
                Role::InletH(k) => {
                    per_step(solver.inlet_flows()[k].energy, &|b| b.inlets[k].energy)
                }
                Role::OutletMdot(k) => {
                    per_step(solver.outlet_flows()[k].mass, &|b| b.outlets[k].mass)
                }
                Role::OutletH(k) => {
                    per_step(solver.outlet_flows()[k].energy, &|b| b.outlets[k].energy)
                }
                Role::OutletT(k) => {
                    let (now, last) = (&solver.outlet_flows()[k], outputs[v.vr as usize]);
                    let left = step.map(|(before, _)| {
                        let b = &before.outlets[k];
                        (now.mass - b.mass, now.mass_temp - b.mass_temp)
                    });
                    match left {
                        Some((m, mt)) if m > 0.0 => mt / m,
                        // Nothing left: the last value, or before anything has, the fluid's.
                        _ if last > 0.0 => last,
                        _ => m
                            .fluids
                            .iter()
                            .map(|f| f.t_mean)
                            .find(|t| t.is_finite())
                            .unwrap_or(self.base_case.simulation.enthalpy_reference),
                    }
                }
                Role::FluidMass(p) => solver.phase_mass(p),
                Role::HoldQ(k) => per_step(solver.hold_energies()[k], &|b| b.holds[k]),
                Role::WallQExt(p) => match step {
                    Some((before, h)) => (solver.external_energies()[p] - before.external[p]) / h,
                    None => solver.external_heat_flow(p),
                },
                Role::WallHeatFlow(p) => self.heat_flow(&m, wall_index(p), step),
                Role::WallEnergy(p) => m.walls[wall_index(p)].energy,
                Role::WallHeatFlux(p) => {
                    let w = &m.walls[wall_index(p)];
                    let q = self.heat_flow(&m, wall_index(p), step);
                    if w.area > 0.0 {
                        q / w.area
                    } else {
                        0.0
                    }
                }
                Role::WallHtc(p) => {
                    let w = &m.walls[wall_index(p)];
                    let q = self.heat_flow(&m, wall_index(p), step);
                    let dt = w.t_surface - finite_or(w.t_ref, w.t_surface);
                    // Undefined while wall and surroundings are at one temperature: 0.
                    if w.area > 0.0 && dt.abs() > 1e-9 * w.t_surface {
                        q / w.area / dt
                    } else {
                        0.0
                    }
                }
                Role::WallTRef(p) => {
                    let w = &m.walls[wall_index(p)];
                    finite_or(w.t_ref, w.t_surface)
                }
                // A fluid an outlet has drained has no temperature: the last one stands.
                Role::FluidTMean(p) => {
                    finite_or(m.fluids[fluid_index(p)].t_mean, outputs[v.vr as usize])
                }
                Role::FluidTMin(p) => {
                    finite_or(m.fluids[fluid_index(p)].t_min, outputs[v.vr as usize])
                }
                Role::FluidTMax(p) => {
                    finite_or(m.fluids[fluid_index(p)].t_max, outputs[v.vr as usize])
                }
                Role::StoredEnergy => m.stored_energy,
            };
            if !value.is_finite() {
                return Err(CallError::failed(format!(
                    "output {} is {value} at t = {} s: the model has left the range it can \
                     represent (check the inputs and heat sources); the outputs keep their last \
                     finite values",
                    v.name,
                    Num(solver.time())
                )));
            }
            outputs[v.vr as usize] = value;
        }
        self.outputs = outputs;
        Ok(())
    }

    fn heat_flow(&self, m: &crate::Monitors, wall: usize, step: Option<(&Energies, f64)>) -> f64 {
        match step {
            // Energy that left the wall during the step over its length: the system side
            // integrating Q * h gets exactly the energy the particles exchanged.
            Some((before, h)) => (m.walls[wall].energy - before.walls[wall]) / h,
            None => m.walls[wall].heat_flow,
        }
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> CallResult {
        if !start.is_finite() {
            return Err(CallError::refused(format!(
                "startTime = {} is not finite",
                Num(start)
            )));
        }
        if let Some(t) = stop {
            if !(t.is_finite() && t > start) {
                return Err(CallError::refused(format!(
                    "stopTime = {t} must be a finite time after startTime = {start}"
                )));
            }
        }
        self.start_time = start;
        self.stop_time = stop;
        self.time = start;
        if self.solver.as_ref().is_some_and(|s| s.time() != start) {
            self.solver = None;
        }
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> CallResult {
        self.solver()?;
        self.state = State::InitializationMode;
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> CallResult {
        let solver = self.solver()?;
        let t = solver.time();
        self.time = t;
        self.refresh_outputs(None)?;
        let mut warnings = Vec::new();
        if let (Some(maps), Some(solver)) = (&mut self.maps, &self.solver) {
            warnings = maps
                .start(&self.base_case, solver, &self.name, self.stop_time)
                .map_err(CallError::refused)?;
        }
        self.state = State::StepComplete;
        map_warnings(warnings)
    }

    /// `fmi2GetString`: the one string variable, `surface_output_dir`.
    pub fn get_string(
        &mut self,
        vrs: &[fmi2ValueReference],
        values: &mut [fmi2String],
    ) -> CallResult {
        for (vr, v) in vrs.iter().zip(values) {
            match &self.maps {
                Some(m) if m.vr == *vr => *v = m.get(),
                _ => return Err(unknown_string(*vr, &self.maps)),
            }
        }
        Ok(())
    }

    /// `fmi2SetString`: `surface_output_dir`, a fixed parameter (until initialisation ends).
    /// Every value is checked before any is kept, so a refused call changes nothing.
    pub fn set_string(&mut self, vrs: &[fmi2ValueReference], values: &[fmi2String]) -> CallResult {
        let mut checked = Vec::with_capacity(vrs.len());
        for (vr, &v) in vrs.iter().zip(values) {
            let Some(m) = self.maps.as_ref().filter(|m| m.vr == *vr) else {
                return Err(unknown_string(*vr, &self.maps));
            };
            if self.state == State::StepComplete {
                return Err(CallError::refused(format!(
                    "{} is a fixed parameter: it can be set only before \
                     fmi2ExitInitializationMode",
                    super::surface_maps::PARAMETER
                )));
            }
            if v.is_null() {
                return Err(CallError::refused(format!(
                    "{} = NULL: expected a folder path (or \"\" for none)",
                    super::surface_maps::PARAMETER
                )));
            }
            // SAFETY: a non-null fmi2String is a NUL-terminated C string (the FMI contract).
            let text = unsafe { std::ffi::CStr::from_ptr(v) };
            checked.push(m.check(text).map_err(CallError::refused)?);
        }
        if let (Some(m), Some(last)) = (self.maps.as_mut(), checked.pop()) {
            m.set(last);
        }
        Ok(())
    }

    pub fn terminate(&mut self) -> CallResult {
        self.state = State::Terminated;
        Ok(())
    }

    pub fn get_real(&mut self, vrs: &[fmi2ValueReference], values: &mut [f64]) -> CallResult {
        if self.state == State::InitializationMode {
            self.solver()?; // parameters may have changed since entering
        }
        for (vr, out) in vrs.iter().zip(values.iter_mut()) {
            let v = self.variable(*vr)?;
            *out = match (v.causality, v.role) {
                (Causality::Parameter, Role::Param(p, prop)) => {
                    let m = &self.materials[p];
                    match prop {
                        Property::Temp0 => m.temp_0,
                        Property::HeatCap => m.heat_cap,
                        Property::HeatCond => m.heat_cond,
                    }
                }
                (Causality::Input, Role::WallT(p)) => self.wall_temperature_input(*vr as usize, p),
                (Causality::Parameter, Role::ThermalAcceleration) => self.inputs[*vr as usize],
                (Causality::Input, _) => self.inputs[*vr as usize],
                _ => self.outputs[*vr as usize],
            };
        }
        Ok(())
    }

    pub fn set_real(&mut self, vrs: &[fmi2ValueReference], values: &[f64]) -> CallResult {
        // Check every value first, so a refused call changes nothing.
        for (vr, &x) in vrs.iter().zip(values) {
            let v = self.variable(*vr)?;
            match v.causality {
                Causality::Output => {
                    return Err(CallError::refused(format!("{} is an output and cannot be set", v.name)))
                }
                Causality::Parameter if !matches!(self.state, State::Instantiated | State::InitializationMode) => {
                    return Err(CallError::refused(format!(
                        "{} is a fixed parameter: it can only be set before fmi2ExitInitializationMode",
                        v.name
                    )))
                }
                _ => {}
            }
            let range = v.role.accepted();
            if !range.contains(x) {
                return Err(CallError::refused(format!(
                    "{} = {} rejected: expected {}",
                    v.name,
                    range.show(x),
                    range.describe()
                )));
            }
            // Known from the case alone: refused here, before the model is even set up.
            if let Role::InletMdot(k) = v.role {
                if let Some(why) = crate::solver::feed_refused(&self.base_case, k, x) {
                    return Err(CallError::refused(format!(
                        "{} = {} kg/s rejected: {why}",
                        v.name,
                        Num(x)
                    )));
                }
            }
            // A speed needs the wall: with a solver, its particles and the speed it holds
            // (a change after initialisation is bounded by max_rpm_step); before one, the
            // case's shapes, which reach at least as far as the particles will.
            if let Role::WallRpm(p) = v.role {
                let refused = match &self.solver {
                    Some(solver) => solver
                        .check_rotation_speed(
                            &self.base_case.phases[p].name,
                            x,
                            self.state == State::StepComplete,
                        )
                        .err()
                        .map(|e| e.to_string()),
                    None => crate::solver::start_rotation_refused(&self.base_case, p, x)
                        .map(|why| format!("{} = {} rpm rejected: {why}", v.name, Num(x))),
                };
                if let Some(message) = refused {
                    return Err(CallError::refused(message));
                }
            }
        }
        for (vr, &x) in vrs.iter().zip(values) {
            let v = self.variables[*vr as usize].clone();
            match v.role {
                Role::ThermalAcceleration => self.inputs[*vr as usize] = x,
                Role::Param(p, prop) => {
                    let m = &mut self.materials[p];
                    match prop {
                        Property::Temp0 => m.temp_0 = x,
                        Property::HeatCap => m.heat_cap = x,
                        Property::HeatCond => m.heat_cond = x,
                    }
                }
                Role::WallT(p) | Role::WallHeatIn(p) | Role::WallTExt(p) | Role::WallGExt(p) => {
                    self.inputs[*vr as usize] = x;
                    let (t, g) = if v.role.is_external() {
                        self.external_inputs(p)
                    } else {
                        (x, x)
                    };
                    if let Some(solver) = &mut self.solver {
                        let name = &self.base_case.phases[p].name;
                        let r = match v.role {
                            Role::WallT(_) => solver.set_wall_temperature(name, x),
                            Role::WallHeatIn(_) => solver.set_heat_source(name, x),
                            _ => solver.set_external(name, t, g),
                        };
                        r.map_err(|e| CallError::failed(e.to_string()))?;
                    }
                }
                Role::WallRpm(p) => {
                    // Before the first step a start value, taken at once; after, checked
                    // against the speed the wall holds now and reached over the next step.
                    let started = self.state == State::StepComplete;
                    if let Some(solver) = &mut self.solver {
                        let name = &self.base_case.phases[p].name;
                        let r = if started {
                            solver.check_rotation_speed(name, x, true)
                        } else {
                            solver.set_rotation_speed(name, x, 0.0)
                        };
                        r.map_err(|e| CallError::refused(e.to_string()))?;
                    }
                    self.inputs[*vr as usize] = x;
                }
                Role::HoldT(k) => {
                    self.inputs[*vr as usize] = x;
                    if let Some(solver) = &mut self.solver {
                        let name = &self.base_case.temperature_regions[k].name;
                        solver
                            .set_hold_temperature(name, x)
                            .map_err(|e| CallError::refused(e.to_string()))?;
                    }
                }
                Role::InletMdot(k) | Role::InletT(k) => {
                    if let Some(solver) = &mut self.solver {
                        let name = &self.base_case.inlets[k].name;
                        let r = if matches!(v.role, Role::InletMdot(_)) {
                            solver.set_inlet_flow(name, x)
                        } else {
                            solver.set_inlet_temperature(name, x)
                        };
                        r.map_err(|e| CallError::refused(e.to_string()))?;
                    }
                    self.inputs[*vr as usize] = x;
                }
                Role::Gravity(_) => {
                    self.inputs[*vr as usize] = x;
                    let g = self.gravity_input();
                    if let Some(solver) = &mut self.solver {
                        solver
                            .set_gravity(g)
                            .map_err(|e| CallError::refused(e.to_string()))?;
                    }
                }
                _ => unreachable!("checked above"),
            }
        }
        Ok(())
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult {
        let tol = 1e-9 * t.abs().max(h.abs()).max(1.0);
        if !(h.is_finite() && h > 0.0) {
            return Err(CallError::refused(format!(
                "communicationStepSize = {h} must be > 0"
            )));
        }
        if !t.is_finite() || (t - self.time).abs() > tol {
            return Err(CallError::refused(format!(
                "currentCommunicationPoint = {t} does not match the FMU's time {}",
                self.time
            )));
        }
        if !limits::resolves(self.time, h) {
            return Err(CallError::refused(format!(
                "communicationStepSize = {} at t = {} s cannot be resolved in double \
                 precision: t + h differs from the step by more than {} of it (start the \
                 experiment closer to 0)",
                Num(h),
                Num(self.time),
                Num(limits::TIME_RESOLUTION)
            )));
        }
        let target = self.time + h;
        if let Some(stop) = self.stop_time {
            if target > stop + tol {
                return Err(CallError::refused(format!(
                    "the step to {} would pass stopTime = {}",
                    Num(target),
                    Num(stop)
                )));
            }
        }
        // Speeds set since the last step: reached at a constant acceleration over this one.
        let speeds: Vec<(usize, f64)> = self
            .variables
            .iter()
            .filter_map(|v| match v.role {
                Role::WallRpm(p) => Some((p, self.inputs[v.vr as usize])),
                _ => None,
            })
            .collect();
        self.solver()?;
        let solver = self.solver.as_mut().expect("built above");
        for (p, rpm) in speeds {
            let name = &self.base_case.phases[p].name;
            let now = solver
                .rotation_speed(name)
                .map_err(|e| CallError::failed(e.to_string()))?;
            // The case's speed in rpm round-trips through rad/s to the last digit only.
            if (rpm - now).abs() > 1e-12 * now.abs().max(1.0) {
                solver
                    .set_rotation_speed(name, rpm, h)
                    .map_err(|e| CallError::refused(e.to_string()))?;
            }
        }
        let before = Energies {
            walls: solver.wall_energies().to_vec(),
            external: solver.external_energies().to_vec(),
            holds: solver.hold_energies().to_vec(),
            inlets: solver.inlet_flows().to_vec(),
            outlets: solver.outlet_flows().to_vec(),
        };
        // By the step itself, not to t + h: the substeps are the same from any start time.
        let substeps = solver.advance_by(h).map_err(|e| {
            if e.changed_nothing() {
                CallError::refused(e.to_string())
            } else {
                CallError::failed(e.to_string())
            }
        })?;
        self.time = target;
        self.log(
            fmi2Status::fmi2OK,
            "logSolver",
            &format!("step to t = {} in {substeps} substeps", Num(target)),
        );
        self.refresh_outputs(Some((&before, h)))?;
        // A map that cannot be written costs the map, not the step: fmi2Warning.
        match (&mut self.maps, &self.solver) {
            (Some(maps), Some(solver)) => map_warnings(maps.write_due(&self.base_case, solver)),
            _ => Ok(()),
        }
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn snapshot(&self) -> FmuState {
        FmuState {
            guid: self.guid.clone(),
            state: self.state,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            materials: self.materials.clone(),
            inputs: self.inputs.clone(),
            outputs: self.outputs.clone(),
            solver: self.solver.as_ref().map(Solver::snapshot),
            maps: self.maps.as_ref().and_then(SurfaceMaps::state),
        }
    }

    /// Checks an FMU state's own values with the rules of the setters (the solver's part is
    /// checked by the solver): a state read back from bytes may have been edited.
    fn check_state(&self, s: &FmuState) -> Result<(), String> {
        if s.guid != self.guid {
            return Err(format!(
                "the FMU state belongs to model {}, this is {}",
                s.guid, self.guid
            ));
        }
        if let Some(m) = &s.maps {
            SurfaceMaps::check_state(&self.base_case, m)?;
        }
        if s.inputs.len() != self.inputs.len()
            || s.outputs.len() != self.outputs.len()
            || s.materials.len() != self.materials.len()
        {
            return Err("the FMU state belongs to another model".into());
        }
        if matches!(s.state, State::Fatal) {
            return Err("the FMU state was taken in the Fatal state".into());
        }
        if !(s.start_time.is_finite() && s.time.is_finite() && s.time >= s.start_time) {
            return Err(format!(
                "the FMU state's time {} s (start {} s) is not a finite time after its start",
                Num(s.time),
                Num(s.start_time)
            ));
        }
        if let Some(stop) = s.stop_time {
            if !(stop.is_finite() && stop > s.start_time) {
                return Err(format!(
                    "the FMU state's stop time {} s is not after its start",
                    Num(stop)
                ));
            }
        }
        for (p, m) in self.base_case.phases.iter().zip(&s.materials) {
            for (what, x, range) in [
                ("temp_0", m.temp_0, limits::TEMPERATURE),
                ("heat_cap", m.heat_cap, limits::HEAT_CAP),
                ("heat_cond", m.heat_cond, limits::HEAT_COND),
            ] {
                if !range.contains(x) {
                    return Err(format!(
                        "the FMU state sets {}.{what} = {}: expected {}",
                        p.name,
                        Num(x),
                        range.describe()
                    ));
                }
            }
        }
        for v in &self.variables {
            let (input, output) = (s.inputs[v.vr as usize], s.outputs[v.vr as usize]);
            let ok = match v.causality {
                // NaN: a wall temperature not set, following temp_0.
                Causality::Input => {
                    (input.is_nan() && matches!(v.role, Role::WallT(_)))
                        || v.role.accepted().contains(input)
                }
                Causality::Parameter if v.role == Role::ThermalAcceleration => {
                    v.role.accepted().contains(input)
                }
                _ => input.is_nan(),
            };
            if !ok {
                return Err(format!(
                    "the FMU state holds {} = {} as input",
                    v.name,
                    Num(input)
                ));
            }
            if v.causality == Causality::Output && !output.is_finite() {
                return Err(format!("the FMU state holds output {} = {output}", v.name));
            }
        }
        Ok(())
    }

    pub fn restore(&mut self, s: &FmuState) -> CallResult {
        self.check_state(s).map_err(CallError::refused)?;
        let previous = self.snapshot();
        self.materials = s.materials.clone();
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.inputs = s.inputs.clone();
        let result = match &s.solver {
            Some(snap) => self.solver().and_then(|solver| {
                solver
                    .restore(snap)
                    .map_err(|e| CallError::refused(e.to_string()))
            }),
            None => {
                self.solver = None;
                Ok(())
            }
        };
        if let Err(e) = result {
            // Leave the instance as it was before the call.
            let _ = self.restore_unchecked(previous);
            return Err(e);
        }
        self.time = s.time;
        self.outputs = s.outputs.clone();
        self.state = s.state;
        // The maps written after the state are taken back: a retried step writes its own.
        if let Some(m) = &mut self.maps {
            m.restore(s.maps.as_ref());
        }
        Ok(())
    }

    fn restore_unchecked(&mut self, s: FmuState) -> CallResult {
        self.materials = s.materials;
        self.inputs = s.inputs;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        if let Some(snap) = &s.solver {
            self.solver()?
                .restore(snap)
                .map_err(|e| CallError::failed(e.to_string()))?;
        }
        self.time = s.time;
        self.outputs = s.outputs;
        self.state = s.state;
        Ok(())
    }
}

/// The warnings of the surface maps as the call's outcome: fmi2Warning with them all.
fn map_warnings(warnings: Vec<String>) -> CallResult {
    if warnings.is_empty() {
        return Ok(());
    }
    Err(CallError {
        status: fmi2Status::fmi2Warning,
        message: warnings.join("; "),
        breaks_instance: false,
    })
}

fn unknown_string(vr: fmi2ValueReference, maps: &Option<SurfaceMaps>) -> CallError {
    CallError::refused(match maps {
        Some(m) => format!(
            "unknown value reference {vr}: the one String variable is {} (value reference {})",
            super::surface_maps::PARAMETER,
            m.vr
        ),
        None => format!("unknown value reference {vr}: this FMU has no String variables"),
    })
}
