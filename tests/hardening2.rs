//! Regression tests of the second hardening round (issue 22): inlet buffers in the set-up
//! budget, inflow within the byte budget, setters that check every value before applying
//! any, surface maps that follow rollbacks, stay bounded and warn, STL files that are one
//! valid solid, the late or misleading failures, and confinement by what paths resolve to.
//! Each is driven the way it was found (case files, the exported FMI functions, states).

mod common;

use std::ffi::CString;
use std::path::Path;
use std::time::Instant;

use common::fmi::{callbacks, fmu_of, instantiate, Fmu};
use common::meshes::{cuboid, write_ascii, write_binary, Mesh};
use sph_thermal::fmi2::exports::*;
use sph_thermal::fmi2::model_description::guid;
use sph_thermal::fmi2::types::fmi2Status::*;
use sph_thermal::fmi2::types::*;
use sph_thermal::fmi2::variables::variables;
use sph_thermal::{geometry, Case, Solver};

fn case_in(dir: &Path, text: &str) -> Result<Case, String> {
    Case::from_toml(text, "case.toml", dir).map_err(|e| e.to_string())
}

fn case_of(text: &str) -> Result<Case, String> {
    case_in(Path::new("."), text)
}

/// Value reference of variable `name` of `text`'s case.
fn vr(text: &str, name: &str) -> u32 {
    variables(&case_of(text).unwrap())
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

/// A 2D pool of oil (2 mm on a 3 mm floor, `pool` m wide from x = 0) under `inlets` (each
/// a `[[inlet]]` table's body), in a domain `width` m wide and 20 mm high, periodic along x
/// when the pool spans it, with `extra` appended (limits, outlets).
fn jets_in(width: f64, pool: f64, inlets: &[String], extra: &str) -> String {
    let periodic = if pool == width {
        "periodic = [true, false]\n"
    } else {
        ""
    };
    let mut s = format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 1.0\nenergy_transport = true\n\
         fluid_dynamics = true\ngravity = [0.0, -9.81]\nsound_speed = 5.0\n\
         [domain]\nlo = [0.0, 0.0]\nhi = [{width}, 0.08]\n{periodic}\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 320.0\nheat_cap = 2000.0\nheat_cond = 0.13\ndyn_visc = 0.05\n\
         [[phase]]\nname = \"floor\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 320.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"floor\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [{pool}, 0.003]\n\
         [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.003]\nhi = [{pool}, 0.005]\n"
    );
    for (k, body) in inlets.iter().enumerate() {
        s += &format!("[[inlet]]\nname = \"jet{k}\"\nphase = \"oil\"\n{body}\n");
    }
    s + extra
}

/// [`jets_in`] with a pool 10 mm wide.
fn jets(width: f64, inlets: &[String], extra: &str) -> String {
    jets_in(width, 0.01, inlets, extra)
}

/// An inlet body: a segment `width` m wide centred at x, feeding downward from y = 0.015.
fn jet(x: f64, width: f64) -> String {
    format!(
        "center = [{x}, 0.015]\nnormal = [0.0, -1.0]\nwidth = {width}\nmass_flow = 0.01\ntemperature = 330.0"
    )
}

/// The message `fmi2Instantiate` logs when it refuses `text` (through `Instance::new`).
fn instantiate_error(text: &str, resources: &Path) -> String {
    use sph_thermal::fmi2::instance::{Instance, Logger};
    let cb = callbacks();
    let logger = Logger::new(&cb, "test", false);
    match Instance::new("test", &guid(text), resources, logger) {
        Ok(_) => panic!("instantiated"),
        Err((_, msg)) => msg,
    }
}

// ---- 1. Inlet buffers in the set-up budget ----------------------------------------------

#[test]
fn inlet_buffers_count_in_the_budget_summed_over_inlets() {
    // Two buffers of 10,000 slots x 3 layers = 30,000 particles each, under a limit of
    // 40,000: each passes alone, their sum does not.
    let text = jets(
        21.0,
        &[jet(5.0, 10.0), jet(16.0, 10.0)],
        "[limits]\nmax_particles = 40000\n",
    );
    let case = case_of(&text).unwrap();
    let e = geometry::check_budget(&case).unwrap_err().to_string();
    println!("{e}");
    let layers = case.inlets[0].layers as f64;
    let est = geometry::estimate(&case).unwrap();
    assert_eq!(est.buffers, 2.0 * 10000.0 * layers);
    assert!(
        e.contains("`inlet[0]`")
            && e.contains(&format!("{} of them in the buffers", est.buffers))
            && e.contains("past the limit of 40000"),
        "{e}"
    );
    // The FMU refuses it at fmi2Instantiate.
    let f = fmu_of(&text);
    unsafe { assert!(instantiate(&f).is_null()) };
    let msg = instantiate_error(&text, &f._dir.path().join("resources"));
    assert!(msg.contains("buffers"), "{msg}");
    // One of them alone fits.
    let one = jets(21.0, &[jet(5.0, 10.0)], "[limits]\nmax_particles = 40000\n");
    assert!(geometry::check_budget(&case_of(&one).unwrap()).is_ok());
}

#[test]
fn a_buffer_past_the_byte_budget_is_refused_at_once_not_allocated() {
    // 360,000 slots x 3 layers: about 1.08e6 particles, 300 MB at the solver's bytes a
    // particle, under max_bytes = 100 MB: refused from the estimate, in well under a second
    // (it used to be laid and tested particle against particle).
    let text = jets(
        370.0,
        &[jet(185.0, 360.0)],
        "[limits]\nmax_bytes = 100000000\n",
    );
    let t = Instant::now();
    let case = case_of(&text).unwrap();
    let e = Solver::new(case).err().expect("refused").to_string();
    let took = t.elapsed().as_secs_f64();
    println!("{e} ({took:.2} s)");
    assert!(
        e.contains("`inlet[0]`") && e.contains("limits.max_bytes") && e.contains("buffers"),
        "{e}"
    );
    assert!(took < 10.0, "refused in {took} s");
    let f = fmu_of(&text);
    unsafe { assert!(instantiate(&f).is_null()) };
}

#[test]
fn buffers_that_pass_the_estimate_but_not_the_count_name_the_set_up_not_inflow() {
    // The count at set-up (regions and buffers as laid) against max_particles: the refusal
    // says "at set-up", not that inflow brought them.
    let text = jets(0.03, &[jet(0.02, 0.008)], "");
    let case = case_of(&text).unwrap();
    let n = Solver::new(case).unwrap().particles().len();
    let tight = jets(
        0.03,
        &[jet(0.02, 0.008)],
        &format!("[limits]\nmax_particles = {}\n", n - 1),
    );
    let e = match Solver::new(case_of(&tight).unwrap()) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    println!("{e}");
    assert!(!e.contains("inflow"), "{e}");
    assert!(
        e.contains("limits.max_particles") && e.contains("particles"),
        "{e}"
    );
}

// ---- 2. Inflow within the byte budget ----------------------------------------------------

#[test]
fn inflow_stops_at_the_byte_budget_by_name() {
    // A jet with no outlet under max_bytes = 1 MB: it grows until the budget, then the
    // step fails naming limits.max_bytes (the particle limit, 2e7, is far off).
    let budget = 120_000.0;
    let text = jets_in(
        0.03,
        0.03,
        &[jet(0.015, 0.008)],
        &format!("[limits]\nmax_bytes = {budget}\n"),
    )
    .replace("mass_flow = 0.01", "mass_flow = 1.0");
    let mut s = Solver::new(case_of(&text).unwrap()).unwrap();
    let before = s.particles().len();
    let err = s.advance_by(2.0).unwrap_err().to_string();
    println!("{err}");
    assert!(
        err.contains("limits.max_bytes") && err.contains("inflow") && err.contains("0.1 MiB"),
        "{err}"
    );
    let n = s.particles().len();
    assert!(n > 2 * before, "it grew first: {before} -> {n}");
    // Held within the budget: what the solver holds stays about under it.
    assert!((s.bytes() as f64) < 1.25 * budget, "{} bytes", s.bytes());
}

// ---- 3 and 8. Setters check every value before applying any ------------------------------

/// Circular Couette flow: a rotor of radius 10 mm (`rpm`) inside a fixed stator; c0 = 0.4
/// m/s, so the rotor's tip passes half of it above about 191 rpm.
fn couette(rpm: f64) -> String {
    format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 10.0\nenergy_transport = true\n\
         fluid_dynamics = true\nref_velocity = 0.04\n\
         [domain]\nlo = [-0.026, -0.026]\nhi = [0.026, 0.026]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.13\ndyn_visc = 1.0\n\
         [[phase]]\nname = \"rotor\"\ntype = \"MOVINGWALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         motion = {{ rotation = {{ center = [0.0, 0.0], rpm = {rpm}, max_rpm_step = 50.0 }} }}\n\
         [[phase]]\nname = \"stator\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"cylinder\"\ncenter = [0.0, 0.0]\nradius = 0.02\n\
         [[region]]\nphase = \"stator\"\nshape = \"cylinder\"\ncenter = [0.0, 0.0]\nradius = 0.024\nshell = 4\n\
         [[region]]\nphase = \"rotor\"\nshape = \"cylinder\"\ncenter = [0.0, 0.0]\nradius = 0.01\n"
    )
}

unsafe fn get(c: fmi2Component, vr: u32) -> f64 {
    let mut v = [0.0];
    unsafe { assert_eq!(fmi2GetReal(c, [vr].as_ptr(), 1, v.as_mut_ptr()), fmi2OK) };
    v[0]
}

#[test]
fn a_refused_set_real_changes_no_value_of_the_call() {
    let text = couette(100.0);
    let (t, rpm) = (vr(&text, "stator.T"), vr(&text, "rotor.rpm"));
    let f = fmu_of(&text);
    unsafe {
        let c = instantiate(&f);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        // Before initialisation (class 8): the tip speed is known from the case's shapes.
        let both = [t, rpm];
        assert_eq!(
            fmi2SetReal(c, both.as_ptr(), 2, [400.0, 20000.0].as_ptr()),
            fmi2Error
        );
        assert_eq!(
            fmi2SetReal(c, [rpm].as_ptr(), 1, [250.0].as_ptr()),
            fmi2Error
        );
        // A start speed within the tip bound is taken, and initialisation then succeeds.
        assert_eq!(fmi2SetReal(c, [rpm].as_ptr(), 1, [150.0].as_ptr()), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(get(c, t), 300.0, "stator.T unchanged");
        assert_eq!(get(c, rpm), 150.0, "the speed taken");
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        // After: past max_rpm_step (50) from the speed held, with a good value first.
        assert_eq!(
            fmi2SetReal(c, both.as_ptr(), 2, [400.0, 220.0].as_ptr()),
            fmi2Error
        );
        assert_eq!(get(c, t), 300.0, "stator.T unchanged");
        assert_eq!(get(c, rpm), 150.0);
        // The tip speed, a change within the step bound.
        assert_eq!(
            fmi2SetReal(c, both.as_ptr(), 2, [400.0, 199.0].as_ptr()),
            fmi2Error
        );
        assert_eq!(get(c, t), 300.0);
        assert_eq!(
            fmi2SetReal(c, both.as_ptr(), 2, [400.0, 160.0].as_ptr()),
            fmi2OK
        );
        assert_eq!(get(c, t), 400.0);
        assert_eq!(fmi2DoStep(c, 0.0, 0.01, 1), fmi2OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn a_start_speed_the_case_allows_always_initialises() {
    // Every speed fmi2SetReal takes before initialisation passes the solver's own check at
    // fmi2EnterInitializationMode (the shapes reach at least as far as the particles).
    let text = couette(100.0);
    let rpm = vr(&text, "rotor.rpm");
    let f = fmu_of(&text);
    for x in [180.0, 189.0, -189.0] {
        unsafe {
            let c = instantiate(&f);
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            if fmi2SetReal(c, [rpm].as_ptr(), 1, [x].as_ptr()) == fmi2OK {
                assert_eq!(fmi2EnterInitializationMode(c), fmi2OK, "{x} rpm");
            }
            fmi2FreeInstance(c);
        }
    }
}

// ---- 4, 5, 6. Surface maps from the FMU ----------------------------------------------------

/// A fixed hot block (an STL of 108 triangles) in oil at rest, mapped every second.
const BLOCK: &str = "[simulation]\ndimension = 3\ndx = 0.01\nend_time = 10.0\nenergy_transport = true\n\
        [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.2]\n\
        [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.15\n\
        [[phase]]\nname = \"block\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 400.0\nheat_cap = 500.0\nheat_cond = 40.0\n\
        [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.2]\n\
        [[region]]\nphase = \"block\"\nshape = \"stl\"\nfile = \"block.stl\"\n\
        [[surface_output]]\nphase = \"block\"\ninterval = 1.0\n";

/// The block's FMU, unpacked.
fn block_fmu() -> Fmu {
    let f = fmu_of(BLOCK);
    write_binary(
        &f._dir.path().join("resources/block.stl"),
        &cuboid([0.05; 3], [0.13, 0.15, 0.11], 3),
    );
    f
}

/// Instantiates the block and sets its map folder (and a stop time, if any): initialised.
unsafe fn block_in(f: &Fmu, out: &Path, stop: Option<f64>) -> (fmi2Component, fmi2Status) {
    let dir_vr = variables(&case_in(&f._dir.path().join("resources"), BLOCK).unwrap()).len() as u32;
    let path = CString::new(out.to_str().unwrap()).unwrap();
    unsafe {
        let c = instantiate(f);
        assert!(!c.is_null());
        let (defined, t) = stop.map_or((0, 0.0), |t| (1, t));
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, defined, t), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(
            fmi2SetString(c, [dir_vr].as_ptr(), 1, [path.as_ptr()].as_ptr()),
            fmi2OK
        );
        (c, fmi2ExitInitializationMode(c))
    }
}

fn block_t(f: &Fmu) -> u32 {
    variables(&case_in(&f._dir.path().join("resources"), BLOCK).unwrap())
        .iter()
        .find(|v| v.name == "block.T")
        .unwrap()
        .vr
}

fn maps_in(out: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".csv"))
        .collect();
    v.sort();
    v
}

#[test]
fn after_a_rollback_the_maps_left_are_those_of_the_accepted_steps() {
    let f = block_fmu();
    let tmp = tempfile::tempdir().unwrap();
    let (implicit, straight) = (tmp.path().join("implicit"), tmp.path().join("straight"));
    let bt = [block_t(&f)];
    unsafe {
        // An implicit master: each step is tried at 500 K, rolled back, and retried at 450 K.
        let (c, s) = block_in(&f, &implicit, None);
        assert_eq!(s, fmi2OK);
        let mut t = 0.0;
        for h in [1.0, 0.5, 0.5, 1.0] {
            let mut state: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut state), fmi2OK);
            assert_eq!(fmi2SetReal(c, bt.as_ptr(), 1, [500.0].as_ptr()), fmi2OK);
            assert_eq!(fmi2DoStep(c, t, h, 1), fmi2OK);
            assert_eq!(fmi2SetFMUstate(c, state), fmi2OK);
            assert_eq!(fmi2FreeFMUstate(c, &mut state), fmi2OK);
            assert_eq!(fmi2SetReal(c, bt.as_ptr(), 1, [450.0].as_ptr()), fmi2OK);
            assert_eq!(fmi2DoStep(c, t, h, 1), fmi2OK);
            t += h;
        }
        // A last attempt rolled back to before a map time and retried short of it: the
        // discarded map is taken back.
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut state), fmi2OK);
        assert_eq!(fmi2DoStep(c, t, 1.0, 1), fmi2OK);
        assert_eq!(fmi2SetFMUstate(c, state), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut state), fmi2OK);
        assert_eq!(fmi2DoStep(c, t, 0.5, 1), fmi2OK);
        fmi2FreeInstance(c);
        // The same accepted steps, straight.
        let (c, s) = block_in(&f, &straight, None);
        assert_eq!(s, fmi2OK);
        let mut t = 0.0;
        for h in [1.0, 0.5, 0.5, 1.0, 0.5] {
            assert_eq!(fmi2SetReal(c, bt.as_ptr(), 1, [450.0].as_ptr()), fmi2OK);
            assert_eq!(fmi2DoStep(c, t, h, 1), fmi2OK);
            t += h;
        }
        fmi2FreeInstance(c);
    }
    let (a, b) = (maps_in(&implicit), maps_in(&straight));
    assert_eq!(a, b);
    assert_eq!(a.len(), 4, "maps at 0, 1, 2 and 3 s: {a:?}");
    for name in &a {
        let x = std::fs::read(implicit.join(name)).unwrap();
        let y = std::fs::read(straight.join(name)).unwrap();
        assert!(x == y, "{name} holds the discarded attempt");
    }
    let (p, q) = (
        std::fs::read_to_string(implicit.join("surface_block.pvd")).unwrap(),
        std::fs::read_to_string(straight.join("surface_block.pvd")).unwrap(),
    );
    assert_eq!(p, q);
}

#[test]
fn the_map_series_is_appended_and_bounded_by_the_experiment() {
    let f = block_fmu();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("maps");
    unsafe {
        // 10^4 maps fit up to stopTime = 9999 s; 2e4 s would be past them: a warning.
        let (c, s) = block_in(&f, &out, Some(20000.0));
        assert_eq!(s, fmi2Warning, "warned at initialisation");
        for k in 0..12 {
            assert_eq!(fmi2DoStep(c, k as f64, 1.0, 1), fmi2OK);
        }
        fmi2FreeInstance(c);
        let (c, s) = block_in(&f, &tmp.path().join("fits"), Some(9999.0));
        assert_eq!(s, fmi2OK);
        fmi2FreeInstance(c);
    }
    // The appended series reads as the one written whole.
    let pvd = std::fs::read_to_string(out.join("surface_block.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 13, "{pvd}");
    assert!(pvd.trim_end().ends_with("</VTKFile>"), "{pvd}");
    assert_eq!(pvd.matches("</Collection>").count(), 1, "{pvd}");
    for k in 0..13 {
        assert!(
            pvd.contains(&format!("file=\"surface_block_{k:05}.vtp\"")),
            "{pvd}"
        );
    }
}

#[test]
fn a_map_that_cannot_be_written_is_a_warning_and_the_run_goes_on() {
    let f = block_fmu();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("maps");
    unsafe {
        let (c, s) = block_in(&f, &out, None);
        assert_eq!(s, fmi2OK);
        // The next map's temporary file is taken by a folder (a full or read-only disk
        // alike): the step is done, the map is not.
        std::fs::create_dir(out.join("surface_block_00001.vtp.tmp")).unwrap();
        assert_eq!(fmi2DoStep(c, 0.0, 1.0, 1), fmi2Warning);
        std::fs::remove_dir(out.join("surface_block_00001.vtp.tmp")).unwrap();
        assert_eq!(fmi2DoStep(c, 1.0, 1.0, 1), fmi2OK, "the instance steps on");
        fmi2FreeInstance(c);
    }
}

#[test]
fn two_instances_cannot_share_one_map_folder() {
    let f = block_fmu();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("shared");
    unsafe {
        let (a, s) = block_in(&f, &out, None);
        assert_eq!(s, fmi2OK);
        let (b, s) = block_in(&f, &out, None);
        assert_eq!(s, fmi2Error, "the second is refused");
        // It stays usable: another folder, and it runs.
        let dir_vr =
            variables(&case_in(&f._dir.path().join("resources"), BLOCK).unwrap()).len() as u32;
        let other = CString::new(tmp.path().join("own").to_str().unwrap()).unwrap();
        assert_eq!(
            fmi2SetString(b, [dir_vr].as_ptr(), 1, [other.as_ptr()].as_ptr()),
            fmi2OK
        );
        assert_eq!(fmi2ExitInitializationMode(b), fmi2OK);
        assert_eq!(fmi2DoStep(a, 0.0, 1.0, 1), fmi2OK);
        assert_eq!(fmi2DoStep(b, 0.0, 1.0, 1), fmi2OK);
        fmi2FreeInstance(a);
        // Freed, the folder is free again.
        let (c, s) = block_in(&f, &out, None);
        assert_eq!(s, fmi2OK);
        fmi2FreeInstance(c);
        fmi2FreeInstance(b);
    }
}

#[test]
fn set_string_keeps_nothing_of_a_refused_call() {
    let f = block_fmu();
    let dir_vr = variables(&case_in(&f._dir.path().join("resources"), BLOCK).unwrap()).len() as u32;
    let good = CString::new("/tmp/good").unwrap();
    let bad = [0xffu8, 0xfe, 0];
    unsafe {
        let c = instantiate(&f);
        let vrs = [dir_vr, dir_vr];
        let values = [good.as_ptr(), bad.as_ptr() as *const std::ffi::c_char];
        assert_eq!(
            fmi2SetString(c, vrs.as_ptr(), 2, values.as_ptr()),
            fmi2Error
        );
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(
            fmi2SetString(c, vrs.as_ptr(), 2, values.as_ptr()),
            fmi2Error
        );
        let mut got = [std::ptr::null::<std::ffi::c_char>()];
        assert_eq!(
            fmi2GetString(c, [dir_vr].as_ptr(), 1, got.as_mut_ptr()),
            fmi2OK
        );
        assert_eq!(
            std::ffi::CStr::from_ptr(got[0]).to_bytes(),
            b"",
            "neither was kept"
        );
        fmi2FreeInstance(c);
    }
}

// ---- 7. STL meshes that are one valid solid ------------------------------------------------

const STL_PHASES: &str = "[[phase]]\nname = \"steel\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 300.0\nheat_cap = 500.0\nheat_cond = 40.0\n";

fn stl_case(file: &str, keys: &str) -> String {
    format!(
        "[simulation]\ndimension = 3\ndx = 0.01\nend_time = 1.0\nenergy_transport = true\n\
         [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [1.0, 1.0, 1.0]\n{STL_PHASES}\
         [[region]]\nphase = \"steel\"\nshape = \"stl\"\nfile = \"{file}\"\n{keys}\n"
    )
}

fn join(a: &Mesh, b: &Mesh) -> Mesh {
    let n = a.0.len() as u32;
    let mut v = a.0.clone();
    v.extend(&b.0);
    let mut f = a.1.clone();
    f.extend(b.1.iter().map(|t| t.map(|i| i + n)));
    (v, f)
}

fn flipped((v, f): Mesh) -> Mesh {
    (v, f.into_iter().map(|[a, b, c]| [a, c, b]).collect())
}

/// Particles of the STL region, or the error.
fn fill(dir: &Path, file: &str, mesh: &Mesh, keys: &str) -> Result<usize, String> {
    write_binary(&dir.join(file), mesh);
    let case = case_in(dir, &stl_case(file, keys))?;
    geometry::generate(&case)
        .map(|p| p.len())
        .map_err(|e| e.to_string())
}

#[test]
fn each_shell_of_an_stl_is_oriented_on_its_own() {
    let dir = tempfile::tempdir().unwrap();
    // 6 x 6 x 6 and 2 x 2 x 2 cubes apart, the small one facing inward: 216 + 8.
    let big = cuboid([0.1; 3], [0.16; 3], 2);
    let small = cuboid([0.5; 3], [0.52; 3], 1);
    let n = fill(
        dir.path(),
        "two.stl",
        &join(&big, &flipped(small.clone())),
        "",
    )
    .unwrap();
    assert_eq!(n, 216 + 8);
    let n = fill(dir.path(), "both_in.stl", &flipped(join(&big, &small)), "").unwrap();
    assert_eq!(n, 216 + 8);
}

#[test]
fn crossing_and_nested_shells_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let a = cuboid([0.1; 3], [0.3; 3], 2);
    let crossing = cuboid([0.25; 3], [0.45; 3], 1);
    let e = fill(dir.path(), "cross.stl", &join(&a, &crossing), "").unwrap_err();
    println!("{e}");
    assert!(
        e.contains("`region[0].file`")
            && e.contains("shell 1 of 2")
            && e.contains("cross each other"),
        "{e}"
    );
    // A bar through a bar: no corner of either lies inside the other.
    let x = cuboid([0.1, 0.45, 0.45], [0.9, 0.55, 0.55], 1);
    let y = cuboid([0.45, 0.1, 0.45], [0.55, 0.9, 0.55], 1);
    let e = fill(dir.path(), "plus.stl", &join(&x, &y), "").unwrap_err();
    assert!(e.contains("cross each other"), "{e}");
    let outer = cuboid([0.1; 3], [0.5; 3], 2);
    let inner = cuboid([0.2; 3], [0.3; 3], 1);
    for mesh in [join(&outer, &inner), join(&outer, &flipped(inner.clone()))] {
        let e = fill(dir.path(), "nested.stl", &mesh, "").unwrap_err();
        println!("{e}");
        assert!(
            e.contains("shell 2 of 2") && e.contains("lies inside shell 1 of 2"),
            "{e}"
        );
    }
}

#[test]
fn a_part_too_small_for_the_spacing_is_refused_not_filled_with_one_particle() {
    let dir = tempfile::tempdir().unwrap();
    // A 1 mm cube placed in units of 1e-20: a part of 1e-20 m.
    let e = fill(
        dir.path(),
        "tiny.stl",
        &cuboid([0.0; 3], [1.0; 3], 1),
        "units = 1e-20\ntranslate = [0.505, 0.505, 0.505]",
    )
    .unwrap_err();
    println!("{e}");
    assert!(
        e.contains("`region[0].file`") && e.contains("encloses"),
        "{e}"
    );
    // A cube of 3.3 spacings fills within the bound.
    let n = fill(dir.path(), "ok.stl", &cuboid([0.1; 3], [0.133; 3], 1), "").unwrap();
    assert!(n >= 27, "{n}");
}

// ---- 9. Late or misleading failures -------------------------------------------------------

#[test]
fn a_buffer_half_a_spacing_inside_a_wall_is_refused_at_set_up() {
    // The floor wall fills y < 3 mm; a jet whose buffer sits in it, half a spacing off its
    // lattice (x = 0.0055: the slots fall between the wall's columns).
    let body = "center = [0.0055, 0.0025]\nnormal = [0.0, 1.0]\nwidth = 0.004\nmass_flow = 0.01\ntemperature = 330.0";
    let text = jets(0.03, &[body.to_string()], "");
    let e = match Solver::new(case_of(&text).unwrap()) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    println!("{e}");
    assert!(
        e.contains("`inlet[0]`") && e.contains("inside region[0]") && e.contains("floor"),
        "{e}"
    );
}

#[test]
fn ascii_stl_in_upper_case_with_tabs_or_a_byte_order_mark_reads_as_plain() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = cuboid([0.1; 3], [0.16; 3], 2);
    write_ascii(&dir.path().join("plain.stl"), &mesh);
    let plain = std::fs::read_to_string(dir.path().join("plain.stl")).unwrap();
    let expected = fill(dir.path(), "b.stl", &mesh, "").unwrap();
    for (name, text) in [
        ("upper.stl", plain.to_uppercase()),
        (
            "tabs.stl",
            plain.replace("  vertex ", "\tvertex\t").replace(' ', "\t"),
        ),
        ("bom.stl", format!("\u{feff}{plain}")),
    ] {
        std::fs::write(dir.path().join(name), text).unwrap();
        let case =
            case_in(dir.path(), &stl_case(name, "")).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(geometry::generate(&case).unwrap().len(), expected, "{name}");
    }
}

#[test]
fn a_huge_translation_is_blamed_on_translate() {
    let dir = tempfile::tempdir().unwrap();
    write_binary(&dir.path().join("c.stl"), &cuboid([0.1; 3], [0.2; 3], 1));
    let e = case_in(
        dir.path(),
        &stl_case("c.stl", "translate = [1e308, 0.0, 0.0]"),
    )
    .unwrap_err();
    println!("{e}");
    assert!(
        e.contains("`region[0].translate`") && !e.contains("`region[0].units`"),
        "{e}"
    );
}

#[test]
fn an_over_long_map_name_is_refused_at_check_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    write_binary(
        &dir.path().join("block.stl"),
        &cuboid([0.05; 3], [0.13, 0.15, 0.11], 3),
    );
    let long = "m".repeat(5000);
    let text = format!("{BLOCK}name = \"{long}\"\n");
    let e = case_in(dir.path(), &text).unwrap_err();
    println!("{}", &e[..e.len().min(300)]);
    assert!(
        e.contains("`surface_output[0].name`") && e.contains("at most 200"),
        "{e}"
    );
}

// ---- 10. Confinement by what paths resolve to; states of another model --------------------

#[test]
fn a_symbolic_link_out_of_the_resources_is_refused() {
    let outside = tempfile::tempdir().unwrap();
    write_binary(
        &outside.path().join("secret.stl"),
        &cuboid([0.05; 3], [0.13, 0.15, 0.11], 3),
    );
    let text = BLOCK.replace("block.stl", "files/block.stl");
    let f = fmu_of(&text);
    let files = f._dir.path().join("resources/files");
    std::fs::create_dir(&files).unwrap();
    std::os::unix::fs::symlink(outside.path().join("secret.stl"), files.join("block.stl")).unwrap();
    unsafe { assert!(instantiate(&f).is_null()) };
    let msg = instantiate_error(&text, &f._dir.path().join("resources"));
    println!("{msg}");
    assert!(
        msg.contains("outside the resources folder") && msg.contains("region[1].file"),
        "{msg}"
    );
}

#[test]
fn an_in_memory_state_of_another_model_is_refused() {
    let a_text = include_str!("../examples/emotor_cooling.toml").to_string();
    // The same shape (variables, particles), another model: another GUID.
    let b_text = format!("{a_text}\n# another model\n");
    let (a, b) = (fmu_of(&a_text), fmu_of(&b_text));
    unsafe {
        let ca = common::fmi::ready(&a, 0.0);
        let cb = common::fmi::ready(&b, 0.0);
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(ca, &mut state), fmi2OK);
        assert_eq!(fmi2SetFMUstate(cb, state), fmi2Error);
        assert_eq!(fmi2DoStep(cb, 0.0, 0.01, 1), fmi2OK, "b is as it was");
        assert_eq!(fmi2SetFMUstate(ca, state), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(ca, &mut state), fmi2OK);
        fmi2FreeInstance(ca);
        fmi2FreeInstance(cb);
    }
}
