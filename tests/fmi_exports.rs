//! The exported FMI functions driven directly: instantiation failures, the state machine,
//! null pointers and refused calls that leave the instance usable.

use std::ffi::CString;
use std::path::Path;
use std::ptr;

use sph_thermal::fmi2::exports::*;
use sph_thermal::fmi2::model_description::guid;
use sph_thermal::fmi2::types::*;

mod common;
use common::fmi::{callbacks, fmu_of as fixture_of, instantiate_as as instantiate, Fmu as Fixture};

fn fixture() -> Fixture {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    fixture_of(&std::fs::read_to_string(root.join("examples/emotor_cooling.toml")).unwrap())
}

use fmi2Status::*;

#[test]
fn instantiate_refuses_what_it_cannot_run() {
    let f = fixture();
    unsafe {
        assert!(instantiate(&f, FMI2_MODEL_EXCHANGE, &f.guid).is_null());
        assert!(instantiate(&f, FMI2_CO_SIMULATION, &CString::new("{wrong}").unwrap()).is_null());
        let cb = callbacks();
        assert!(fmi2Instantiate(
            c"x".as_ptr(),
            FMI2_CO_SIMULATION,
            f.guid.as_ptr(),
            ptr::null(),
            &cb,
            0,
            0
        )
        .is_null());
        assert!(fmi2Instantiate(
            c"x".as_ptr(),
            FMI2_CO_SIMULATION,
            f.guid.as_ptr(),
            f.resources.as_ptr(),
            ptr::null(),
            0,
            0
        )
        .is_null());
        let c = instantiate(&f, FMI2_CO_SIMULATION, &f.guid);
        assert!(!c.is_null());
        fmi2FreeInstance(c);
        fmi2FreeInstance(ptr::null_mut());
        // A broken case whose GUID matches (so only the case itself is wrong) is refused.
        let broken = "[simulation]\ndimension = 4\n";
        std::fs::write(f._dir.path().join("resources/case.toml"), broken).unwrap();
        let g = CString::new(guid(broken)).unwrap();
        assert!(instantiate(&f, FMI2_CO_SIMULATION, &g).is_null());
        std::fs::remove_file(f._dir.path().join("resources/case.toml")).unwrap();
        assert!(instantiate(&f, FMI2_CO_SIMULATION, &f.guid).is_null());
    }
}

#[test]
fn state_machine_follows_the_standard() {
    let f = fixture();
    unsafe {
        let c = instantiate(&f, FMI2_CO_SIMULATION, &f.guid);
        let mut v = [0.0f64; 1];
        let vr = [0u32];
        // Instantiated: no stepping, no reading outputs.
        assert_eq!(fmi2DoStep(c, 0.0, 1.0, 0), fmi2Error);
        assert_eq!(fmi2GetReal(c, vr.as_ptr(), 1, v.as_mut_ptr()), fmi2Error);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2Error);
        assert_eq!(fmi2Terminate(c), fmi2Error);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2Error);
        assert_eq!(fmi2GetReal(c, vr.as_ptr(), 1, v.as_mut_ptr()), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2Error);
        // Null arrays with a non-zero length are refused; nothing changes.
        assert_eq!(fmi2GetReal(c, ptr::null(), 1, v.as_mut_ptr()), fmi2Error);
        assert_eq!(fmi2SetReal(c, vr.as_ptr(), 1, ptr::null()), fmi2Error);
        assert_eq!(fmi2GetReal(c, ptr::null(), 0, ptr::null_mut()), fmi2OK);
        assert_eq!(fmi2GetFMUstate(c, ptr::null_mut()), fmi2Error);
        assert_eq!(fmi2SetFMUstate(c, ptr::null_mut()), fmi2Error);
        assert_eq!(fmi2DoStep(c, 0.0, -1.0, 0), fmi2Error);
        assert_eq!(fmi2DoStep(c, 0.0, 1.0, 0), fmi2OK);
        // Asynchronous steps never run: nothing to cancel; status queries answer.
        assert_eq!(fmi2CancelStep(c), fmi2Error);
        let mut t = 0.0;
        assert_eq!(
            fmi2GetRealStatus(c, FMI2_LAST_SUCCESSFUL_TIME, &mut t),
            fmi2OK
        );
        assert_eq!(t, 1.0);
        let mut s = fmi2Error;
        assert_eq!(fmi2GetStatus(c, FMI2_DO_STEP_STATUS, &mut s), fmi2OK);
        assert_eq!(s, fmi2OK);
        // Unsupported functions say so with fmi2Error and leave the instance usable.
        assert_eq!(
            fmi2GetDirectionalDerivative(
                c,
                ptr::null(),
                0,
                ptr::null(),
                0,
                ptr::null(),
                ptr::null_mut()
            ),
            fmi2Error
        );
        assert_eq!(
            fmi2SetRealInputDerivatives(c, ptr::null(), 0, ptr::null(), ptr::null()),
            fmi2Error
        );
        assert_eq!(
            fmi2GetRealOutputDerivatives(c, ptr::null(), 0, ptr::null(), ptr::null_mut()),
            fmi2Error
        );
        assert_eq!(fmi2DoStep(c, 1.0, 1.0, 0), fmi2OK);
        // Terminated: reading is allowed, stepping is not; reset starts over.
        assert_eq!(fmi2Terminate(c), fmi2OK);
        assert_eq!(fmi2GetReal(c, vr.as_ptr(), 1, v.as_mut_ptr()), fmi2OK);
        assert_eq!(fmi2DoStep(c, 2.0, 1.0, 0), fmi2Error);
        assert_eq!(fmi2Reset(c), fmi2OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn fmu_states_round_trip_through_bytes() {
    let f = fixture();
    unsafe {
        let c = instantiate(&f, FMI2_CO_SIMULATION, &f.guid);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 1.0, 0), fmi2OK);
        let mut state: fmi2FMUstate = ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut state), fmi2OK);
        // Taking a state again reuses the allocation.
        let first = state;
        assert_eq!(fmi2GetFMUstate(c, &mut state), fmi2OK);
        assert_eq!(state, first);
        let mut size = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(c, state, &mut size), fmi2OK);
        let mut buf = vec![0 as fmi2Byte; size];
        assert_eq!(
            fmi2SerializeFMUstate(c, state, buf.as_mut_ptr(), size - 1),
            fmi2Error
        );
        assert_eq!(
            fmi2SerializeFMUstate(c, state, buf.as_mut_ptr(), size),
            fmi2OK
        );
        let mut back: fmi2FMUstate = ptr::null_mut();
        assert_eq!(
            fmi2DeSerializeFMUstate(c, buf.as_ptr(), size, &mut back),
            fmi2OK
        );
        assert_eq!(fmi2DoStep(c, 1.0, 1.0, 0), fmi2OK);
        let vr = [4u32]; // housing.Q
        let mut after = [0.0];
        fmi2GetReal(c, vr.as_ptr(), 1, after.as_mut_ptr());
        assert_eq!(fmi2SetFMUstate(c, back), fmi2OK);
        assert_eq!(fmi2DoStep(c, 1.0, 1.0, 0), fmi2OK);
        let mut again = [0.0];
        fmi2GetReal(c, vr.as_ptr(), 1, again.as_mut_ptr());
        assert_eq!(after[0].to_bits(), again[0].to_bits());
        assert_eq!(fmi2FreeFMUstate(c, &mut state), fmi2OK);
        assert!(state.is_null());
        assert_eq!(fmi2FreeFMUstate(c, &mut back), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut back), fmi2OK); // NULL: nothing to do
        fmi2FreeInstance(c);
    }
}

#[test]
fn every_cosimulation_function_is_exported() {
    // The list the FMU promises, checked against the symbols of the built library.
    let exe = std::env::current_exe().unwrap();
    let lib = exe.parent().unwrap().join("libsph_thermal.so");
    let nm = std::process::Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(&lib)
        .output()
        .expect("nm (binutils) is installed");
    let symbols = String::from_utf8_lossy(&nm.stdout);
    for f in FUNCTIONS {
        assert!(
            symbols.lines().any(|l| l.ends_with(&format!(" T {f}"))),
            "{f} is not exported"
        );
    }
    assert_eq!(FUNCTIONS.len(), 34);
}

/// A small moving case: oil between a turning, evolving rotor and a fixed stator at 350 K
/// (shared with the fmpy test of moving cases).
const MOVING: &str = include_str!("cases/rotor_2d.toml");

#[test]
fn a_moving_case_steps_and_rolls_back_as_an_fmu() {
    let f = fixture_of(MOVING);
    unsafe {
        let c = instantiate(&f, FMI2_CO_SIMULATION, &f.guid);
        assert!(!c.is_null());
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.05, 0), fmi2OK);
        let mut state: fmi2FMUstate = ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut state), fmi2OK);
        let mut size = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(c, state, &mut size), fmi2OK);
        let mut buf = vec![0 as fmi2Byte; size];
        assert_eq!(
            fmi2SerializeFMUstate(c, state, buf.as_mut_ptr(), size),
            fmi2OK
        );
        let mut back: fmi2FMUstate = ptr::null_mut();
        assert_eq!(
            fmi2DeSerializeFMUstate(c, buf.as_ptr(), size, &mut back),
            fmi2OK
        );
        // The stator's heat flow and the rotor's mean temperature, by name.
        let case = sph_thermal::Case::from_toml(MOVING, "case.toml", Path::new(".")).unwrap();
        let vars = sph_thermal::fmi2::variables::variables(&case);
        let vr_of = |name: &str| -> u32 {
            vars.iter()
                .find(|v| v.name == name)
                .unwrap_or_else(|| panic!("no variable {name}"))
                .vr
        };
        let vrs = [vr_of("stator.Q"), vr_of("rotor.T")];
        let read = |c| {
            let mut out = [0.0; 2];
            assert_eq!(fmi2GetReal(c, vrs.as_ptr(), 2, out.as_mut_ptr()), fmi2OK);
            out
        };
        assert_eq!(fmi2DoStep(c, 0.05, 0.05, 0), fmi2OK);
        let after = read(c);
        // Heat flows from the hot stator into the oil.
        assert!(after[0] > 0.0, "{after:?}");
        assert_eq!(fmi2SetFMUstate(c, back), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.05, 0.05, 0), fmi2OK);
        let again = read(c);
        assert_eq!(after.map(f64::to_bits), again.map(f64::to_bits));
        assert_eq!(fmi2FreeFMUstate(c, &mut state), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut back), fmi2OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn the_gear_splash_example_steps_as_an_fmu() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("examples/gear_splash.toml")).unwrap();
    let f = fixture_of(&text);
    let case = sph_thermal::Case::from_toml(&text, "case.toml", Path::new(".")).unwrap();
    let vars = sph_thermal::fmi2::variables::variables(&case);
    let var = |name: &str| {
        vars.iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("no variable {name}"))
    };
    // The fixed housing's temperature is an input, the evolving disk's an output.
    assert_eq!(var("housing.T").causality.as_str(), "input");
    assert_eq!(var("disk.T").causality.as_str(), "output");
    unsafe {
        let c = instantiate(&f, FMI2_CO_SIMULATION, &f.guid);
        assert!(!c.is_null());
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        // Half a millisecond: a dozen fluid steps of the 3D case.
        assert_eq!(fmi2DoStep(c, 0.0, 5e-4, 0), fmi2OK);
        let vrs = [var("housing.Q").vr, var("disk.Q").vr, var("disk.T").vr];
        let mut out = [0.0; 3];
        assert_eq!(fmi2GetReal(c, vrs.as_ptr(), 3, out.as_mut_ptr()), fmi2OK);
        // Heat leaves the 360 K housing and the 390 K disk into the 320 K oil.
        assert!(out[0] > 0.0 && out[1] > 0.0, "{out:?}");
        assert!(out[2] < 390.0 && out[2] > 389.9, "{out:?}");
        fmi2FreeInstance(c);
    }
}
