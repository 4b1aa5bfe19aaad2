//! An FMU unpacked into a temporary folder and driven through the exported functions, for
//! the tests that play importer (hardening, fuzzing).

use std::ffi::CString;
use std::ptr;

use sph_thermal::fmi2::exports::*;
use sph_thermal::fmi2::model_description::guid;
use sph_thermal::fmi2::types::*;

use fmi2Status::*;

pub struct Fmu {
    pub _dir: tempfile::TempDir,
    pub resources: CString,
    pub guid: CString,
}

pub fn fmu_of(text: &str) -> Fmu {
    let dir = tempfile::tempdir().unwrap();
    let res = dir.path().join("resources");
    std::fs::create_dir(&res).unwrap();
    std::fs::write(res.join("case.toml"), text).unwrap();
    Fmu {
        resources: CString::new(format!("file://{}", res.display())).unwrap(),
        guid: CString::new(guid(text)).unwrap(),
        _dir: dir,
    }
}

pub fn callbacks() -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: ptr::null_mut(),
    }
}

pub unsafe fn instantiate(f: &Fmu) -> fmi2Component {
    unsafe { instantiate_as(f, FMI2_CO_SIMULATION, &f.guid) }
}

/// `fmi2Instantiate` with the given type and GUID (which may be wrong, for the tests of
/// refusals).
pub unsafe fn instantiate_as(f: &Fmu, kind: fmi2Type, guid: &CString) -> fmi2Component {
    let cb = callbacks();
    unsafe {
        fmi2Instantiate(
            c"test".as_ptr(),
            kind,
            guid.as_ptr(),
            f.resources.as_ptr(),
            &cb,
            FMI2_FALSE,
            FMI2_FALSE,
        )
    }
}

/// Instantiated, set up from `start` (no stop time) and initialised.
pub unsafe fn ready(f: &Fmu, start: f64) -> fmi2Component {
    unsafe {
        let c = instantiate(f);
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, start, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        c
    }
}

/// Every output of the bundled case (value references 0..=16 hold outputs and inputs).
pub unsafe fn reals(c: fmi2Component) -> Vec<f64> {
    let vrs: Vec<u32> = (0..17).collect();
    let mut out = vec![0.0; vrs.len()];
    unsafe {
        assert_eq!(
            fmi2GetReal(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()),
            fmi2OK
        );
    }
    out
}

pub unsafe fn serialized(c: fmi2Component) -> Vec<u8> {
    unsafe {
        let mut s: fmi2FMUstate = ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
        let mut size = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(c, s, &mut size), fmi2OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            fmi2SerializeFMUstate(c, s, bytes.as_mut_ptr() as *mut fmi2Byte, size),
            fmi2OK
        );
        assert_eq!(fmi2FreeFMUstate(c, &mut s), fmi2OK);
        bytes
    }
}

/// Deserialises `bytes` and sets the state: the two statuses.
pub unsafe fn load(c: fmi2Component, bytes: &[u8]) -> (fmi2Status, fmi2Status) {
    unsafe {
        let mut s: fmi2FMUstate = ptr::null_mut();
        let read =
            fmi2DeSerializeFMUstate(c, bytes.as_ptr() as *const fmi2Byte, bytes.len(), &mut s);
        if read != fmi2OK {
            return (read, fmi2Error);
        }
        let set = fmi2SetFMUstate(c, s);
        fmi2FreeFMUstate(c, &mut s);
        (read, set)
    }
}
