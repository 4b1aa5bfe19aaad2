//! The 34 exported functions of FMI 2.0 Co-Simulation. Each is thin: check the pointer,
//! check the call against the state table, catch any panic, and hand over to [`Instance`].
//!
//! Status handling: a call refused for its arguments (null pointer, unknown value reference,
//! NaN input, illegal call sequence) returns `fmi2Error` and changes nothing, so the instance
//! stays usable; a failure of the model while carrying out a call returns `fmi2Error` and
//! moves the instance to the Error state (from which fmi2SetFMUstate, fmi2Reset and
//! fmi2FreeInstance recover or end it); a panic returns `fmi2Fatal` and moves it to Fatal, from
//! which only fmi2FreeInstance is allowed. No panic crosses the C boundary.

// The safety contract of every function here is the FMI 2.0 standard's: pointers are valid
// for the lengths given, and `c` is a component returned by fmi2Instantiate.
#![allow(clippy::missing_safety_doc, non_snake_case)]

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

use super::fmu_state;
use super::instance::{resource_dir, CallError, CallResult, FmuState, Instance, Logger};
use super::state::{Mask, State};
use super::types::*;

/// Every function an importer binds for FMI 2.0 Co-Simulation (fmpy binds all of them).
pub const FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `f` on the instance behind `c` if `allowed` contains its state, in the library's own
/// thread pool (`crate::threads`); messages are held and sent to the importer's logger on its
/// own thread once the call is done.
unsafe fn call(
    c: fmi2Component,
    name: &str,
    allowed: Mask,
    f: impl FnOnce(&mut Instance) -> CallResult,
) -> fmi2Status {
    // SAFETY: a non-null component is one fmi2Instantiate returned (the FMI contract).
    let Some(inst) = (unsafe { (c as *mut Instance).as_mut() }) else {
        return fmi2Status::fmi2Error;
    };
    inst.logger.hold();
    // SAFETY: this thread waits for the call, which logs only through the held logger.
    let status = unsafe { crate::threads::run_unsend(|| guarded(inst, name, allowed, f)) };
    // The logger only forwards; guard it too.
    let _ = catch_unwind(AssertUnwindSafe(|| inst.logger.flush()));
    status
}

/// The body of [`call`]: state check, logging and the panic guard.
fn guarded(
    inst: &mut Instance,
    name: &str,
    allowed: Mask,
    f: impl FnOnce(&mut Instance) -> CallResult,
) -> fmi2Status {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        if !allowed.contains(inst.state) {
            inst.log(
                fmi2Status::fmi2Error,
                "logStatusError",
                &format!(
                    "{name}: illegal call sequence: not allowed in state {:?}",
                    inst.state
                ),
            );
            return fmi2Status::fmi2Error;
        }
        inst.log(fmi2Status::fmi2OK, "logCalls", name);
        match f(inst) {
            Ok(()) => fmi2Status::fmi2OK,
            Err(e) => {
                let category = if e.status == fmi2Status::fmi2Warning {
                    "logStatusWarning"
                } else {
                    "logStatusError"
                };
                inst.log(e.status, category, &format!("{name}: {}", e.message));
                if e.breaks_instance {
                    inst.state = State::Error;
                }
                e.status
            }
        }
    }));
    match outcome {
        Ok(status) => status,
        Err(p) => {
            inst.state = State::Fatal;
            let msg = format!("{name}: internal error: {}", panic_message(p.as_ref()));
            // The logger only formats and forwards; guard it too.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                inst.log(fmi2Status::fmi2Fatal, "logStatusFatal", &msg)
            }));
            fmi2Status::fmi2Fatal
        }
    }
}

/// A C array as a slice; a null pointer is allowed only for an empty array.
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> CallResult<&'a [T]> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(CallError::refused(format!("{what} is NULL")))
    } else {
        // SAFETY: the caller guarantees `n` valid elements (FMI contract).
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> CallResult<&'a mut [T]> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(CallError::refused(format!("{what} is NULL")))
    } else {
        // SAFETY: as for `slice`.
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

unsafe fn string<'a>(p: fmi2String, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: FMI strings are NUL-terminated.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .map_err(|_| format!("{what} is not valid UTF-8"))
}

/// Variables of a type this FMU has none of: only empty requests succeed.
fn no_variables(kind: &str, vrs: &[fmi2ValueReference]) -> CallResult {
    match vrs.first() {
        None => Ok(()),
        Some(vr) => Err(CallError::refused(format!(
            "unknown value reference {vr}: this FMU has no {kind} variables"
        ))),
    }
}

fn unsupported(what: &str) -> CallResult {
    Err(CallError::refused(format!(
        "{what} is not supported by this FMU"
    )))
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetDebugLogging", Mask::SET_DEBUG_LOGGING, |inst| {
            let raw = slice(categories, n, "categories")?;
            let mut names = Vec::with_capacity(n);
            for &p in raw {
                names.push(
                    string(p, "category")
                        .map_err(CallError::refused)?
                        .to_string(),
                );
            }
            inst.logger.set(logging_on != FMI2_FALSE, &names)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let outcome = catch_unwind(AssertUnwindSafe(|| -> fmi2Component {
        // SAFETY: the importer passes a valid callback struct or NULL.
        let Some(functions) = (unsafe { functions.as_ref() }) else {
            return ptr::null_mut();
        };
        let name = unsafe { string(instance_name, "instanceName") }
            .unwrap_or("sph_thermal")
            .to_string();
        let logger = Logger::new(functions, &name, logging_on != FMI2_FALSE);
        let fail = |logger: &Logger, msg: &str| -> fmi2Component {
            logger.log(
                fmi2Status::fmi2Error,
                "logStatusError",
                &format!("fmi2Instantiate: {msg}"),
            );
            ptr::null_mut()
        };
        if fmu_type != FMI2_CO_SIMULATION {
            return fail(
                &logger,
                "this FMU supports Co-Simulation only (fmuType = fmi2CoSimulation)",
            );
        }
        let guid = match unsafe { string(guid, "fmuGUID") } {
            Ok(g) => g,
            Err(e) => return fail(&logger, &e),
        };
        let location = match unsafe { string(resource_location, "fmuResourceLocation") } {
            Ok(l) => l,
            Err(e) => return fail(&logger, &e),
        };
        let dir = match resource_dir(location) {
            Ok(d) => d,
            Err(e) => return fail(&logger, &e),
        };
        if let Err(e) = crate::threads::acquire() {
            return fail(&logger, &e);
        }
        logger.hold();
        // SAFETY: this thread waits for the call, which logs only through the held logger.
        let made = unsafe {
            crate::threads::run_unsend(move || {
                catch_unwind(AssertUnwindSafe(|| {
                    Instance::new(&name, guid, &dir, logger)
                }))
            })
        };
        match made {
            Ok(Ok(inst)) => {
                inst.logger.flush();
                Box::into_raw(Box::new(inst)) as fmi2Component
            }
            Ok(Err((logger, msg))) => {
                logger.flush();
                crate::threads::release();
                fail(&logger, &msg)
            }
            Err(_) => {
                crate::threads::release();
                ptr::null_mut()
            }
        }
    }));
    outcome.unwrap_or(ptr::null_mut())
}

/// Frees the instance; freeing the last one ends the library's worker threads (joined), so the
/// importer may unload the library as soon as this returns.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `c` came from Box::into_raw in fmi2Instantiate and is freed once.
        let inst = unsafe { Box::from_raw(c as *mut Instance) };
        // SAFETY: dropping an instance logs nothing and this thread waits for it.
        unsafe { crate::threads::run_unsend(move || drop(inst)) };
    }));
    crate::threads::release();
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetupExperiment", Mask::SETUP_EXPERIMENT, |inst| {
            let stop = (stop_time_defined != FMI2_FALSE).then_some(stop_time);
            inst.setup_experiment(start_time, stop)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(
            c,
            "fmi2EnterInitializationMode",
            Mask::ENTER_INITIALIZATION_MODE,
            |inst| inst.enter_initialization_mode(),
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(
            c,
            "fmi2ExitInitializationMode",
            Mask::EXIT_INITIALIZATION_MODE,
            |inst| inst.exit_initialization_mode(),
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe { call(c, "fmi2Terminate", Mask::TERMINATE, |inst| inst.terminate()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, "fmi2Reset", Mask::RESET, |inst| {
            inst.reset();
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetReal", Mask::GET, |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            let values = slice_mut(value, nvr, "value")?;
            inst.get_real(vrs, values)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetInteger", Mask::GET, |_| {
            slice_mut(value, nvr, "value")?;
            no_variables("Integer", slice(vr, nvr, "vr")?)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetBoolean", Mask::GET, |_| {
            slice_mut(value, nvr, "value")?;
            no_variables("Boolean", slice(vr, nvr, "vr")?)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetString", Mask::GET, |inst| {
            let values = slice_mut(value, nvr, "value")?;
            inst.get_string(slice(vr, nvr, "vr")?, values)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetReal", Mask::SET, |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            let values = slice(value, nvr, "value")?;
            inst.set_real(vrs, values)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetInteger", Mask::SET, |_| {
            slice(value, nvr, "value")?;
            no_variables("Integer", slice(vr, nvr, "vr")?)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetBoolean", Mask::SET, |_| {
            slice(value, nvr, "value")?;
            no_variables("Boolean", slice(vr, nvr, "vr")?)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetString", Mask::SET, |inst| {
            let values = slice(value, nvr, "value")?;
            inst.set_string(slice(vr, nvr, "vr")?, values)
        })
    }
}

/// Stores `state` behind `*out`, reusing the allocation an earlier state left there.
unsafe fn store_state(out: *mut fmi2FMUstate, state: FmuState) {
    // SAFETY: `out` is non-null (checked by the callers); a non-null `*out` is a state this
    // FMU allocated (the FMI contract).
    unsafe {
        if (*out).is_null() {
            *out = Box::into_raw(Box::new(state)) as fmi2FMUstate;
        } else {
            *((*out) as *mut FmuState) = state;
        }
    }
}

unsafe fn state_ref<'a>(s: fmi2FMUstate) -> CallResult<&'a FmuState> {
    // SAFETY: a non-null state is one this FMU allocated (the FMI contract).
    unsafe { (s as *const FmuState).as_ref() }.ok_or_else(|| CallError::refused("FMUstate is NULL"))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, out: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetFMUstate", Mask::FMU_STATE, |inst| {
            if out.is_null() {
                return Err(CallError::refused("FMUstate is NULL"));
            }
            store_state(out, inst.snapshot());
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, s: fmi2FMUstate) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetFMUstate", Mask::FMU_STATE, |inst| {
            let state = state_ref(s)?.clone();
            inst.restore(&state)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        call(c, "fmi2FreeFMUstate", Mask::FMU_STATE, |_| {
            if !s.is_null() && !(*s).is_null() {
                drop(Box::from_raw((*s) as *mut FmuState));
                *s = ptr::null_mut();
            }
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    s: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SerializedFMUstateSize", Mask::FMU_STATE, |inst| {
            let state = state_ref(s)?;
            if size.is_null() {
                return Err(CallError::refused("size is NULL"));
            }
            *size = fmu_state::serialize(&inst.guid, state).len();
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    s: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SerializeFMUstate", Mask::FMU_STATE, |inst| {
            let state = state_ref(s)?;
            let data = fmu_state::serialize(&inst.guid, state);
            if size < data.len() {
                return Err(CallError::refused(format!(
                    "buffer of {size} bytes is smaller than the state ({} bytes)",
                    data.len()
                )));
            }
            let out = slice_mut(bytes as *mut u8, data.len(), "serializedState")?;
            out.copy_from_slice(&data);
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    out: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2DeSerializeFMUstate", Mask::FMU_STATE, |inst| {
            if out.is_null() {
                return Err(CallError::refused("FMUstate is NULL"));
            }
            let data = slice(bytes as *const u8, size, "serializedState")?;
            let state = fmu_state::deserialize(&inst.guid, data).map_err(CallError::refused)?;
            store_state(out, state);
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _unknown: *const fmi2ValueReference,
    _n_unknown: usize,
    _known: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const fmi2Real,
    _dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(
            c,
            "fmi2GetDirectionalDerivative",
            Mask::DIRECTIONAL_DERIVATIVE,
            |_| unsupported("fmi2GetDirectionalDerivative (providesDirectionalDerivative = false)"),
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        call(
            c,
            "fmi2SetRealInputDerivatives",
            Mask::SET_INPUT_DERIVATIVES,
            |_| unsupported("fmi2SetRealInputDerivatives (canInterpolateInputs = false)"),
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(
            c,
            "fmi2GetRealOutputDerivatives",
            Mask::GET_OUTPUT_DERIVATIVES,
            |_| unsupported("fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder = 0)"),
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2DoStep", Mask::DO_STEP, |inst| {
            inst.do_step(current_communication_point, communication_step_size)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe { call(c, "fmi2CancelStep", Mask::CANCEL_STEP, |_| Ok(())) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetStatus", Mask::GET_STATUS, |_| {
            if value.is_null() {
                return Err(CallError::refused("value is NULL"));
            }
            match kind {
                // Steps run synchronously: the last one has always completed.
                FMI2_DO_STEP_STATUS => {
                    *value = fmi2Status::fmi2OK;
                    Ok(())
                }
                _ => unsupported("fmi2GetStatus for this status kind"),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetRealStatus", Mask::GET_STATUS, |inst| {
            if value.is_null() {
                return Err(CallError::refused("value is NULL"));
            }
            match kind {
                FMI2_LAST_SUCCESSFUL_TIME => {
                    *value = inst.time();
                    Ok(())
                }
                _ => unsupported("fmi2GetRealStatus for this status kind"),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    _kind: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetIntegerStatus", Mask::GET_STATUS, |_| {
            unsupported("fmi2GetIntegerStatus (no integer status kinds exist)")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetBooleanStatus", Mask::GET_STATUS, |_| {
            if value.is_null() {
                return Err(CallError::refused("value is NULL"));
            }
            match kind {
                // The slave never asks to end the simulation by itself.
                FMI2_TERMINATED => {
                    *value = FMI2_FALSE;
                    Ok(())
                }
                _ => unsupported("fmi2GetBooleanStatus for this status kind"),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    _kind: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetStringStatus", Mask::GET_STATUS, |_| {
            unsupported("fmi2GetStringStatus (no asynchronous steps)")
        })
    }
}
