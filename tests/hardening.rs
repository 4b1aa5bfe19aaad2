//! Regression tests of the hardening issue: each defect an adversarial user found, driven the
//! way they drove it (case files, the exported FMI functions, the C API, tampered states), and
//! checked to end in a clear refusal that leaves everything usable.

use std::ffi::CString;
use std::path::Path;

use sph_thermal::case::Case;
use sph_thermal::fmi2::exports::*;
use sph_thermal::fmi2::fmu_state;
use sph_thermal::fmi2::instance::{resource_dir, Instance, Logger};
use sph_thermal::fmi2::model_description::guid;
use sph_thermal::fmi2::types::*;
use sph_thermal::Solver;

use fmi2Status::*;

mod common;
use common::fmi::*;

const EMOTOR: &str = include_str!("../examples/emotor_cooling.toml");

fn case_of(text: &str) -> Result<Case, String> {
    Case::from_toml(text, "<test>", Path::new(".")).map_err(|e| e.to_string())
}

fn solver_of(text: &str) -> Result<Solver, String> {
    Solver::new(case_of(text)?).map_err(|e| e.to_string())
}

/// The bundled case with one `key = value` line replaced (the first line starting `key =`
/// after `after`, a line of the file).
fn emotor_with(after: &str, key: &str, value: &str) -> String {
    let start = EMOTOR.find(after).expect("anchor in the case");
    let at = start + EMOTOR[start..].find(&format!("\n{key} =")).expect("key") + 1;
    let end = at + EMOTOR[at..].find('\n').unwrap();
    format!("{}{key} = {value}{}", &EMOTOR[..at], &EMOTOR[end..])
}

/// A small 2D case: oil between a fixed wall and an evolving one, in the given domain.
fn small_case(lo: [f64; 2], hi: [f64; 2], extra: &str) -> String {
    format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 1.0\nenergy_transport = true\n{extra}\n\
         [domain]\nlo = {lo:?}\nhi = {hi:?}\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 330.0\nheat_cap = 2000.0\nheat_cond = 0.13\n\
         [[phase]]\nname = \"wall\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 350.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.012, 0.008]\n\
         [[region]]\nphase = \"wall\"\nshape = \"box\"\nlo = [-0.004, 0.0]\nhi = [0.0, 0.008]\n"
    )
}

/// The message an instance's construction fails with.
fn instantiate_error(text: &str, resources: &Path) -> String {
    let cb = callbacks();
    let logger = Logger::new(&cb, "test", false);
    match Instance::new("test", &guid(text), resources, logger) {
        Ok(_) => panic!("instantiated"),
        Err((_, msg)) => msg,
    }
}

const HOUSING_T: u32 = 3;
const WINDING_Q_IN: u32 = 15;
const OIL_HEAT_COND: u32 = 19;

#[test]
fn a_case_past_its_particle_budget_is_refused_before_anything_is_allocated() {
    // dx = 1e-6 in the bundled 24 x 8 mm slice: about 1.9e8 particles.
    let text = emotor_with("[simulation]", "dx", "1e-6");
    let err = solver_of(&text).err().expect("refused");
    println!("{err}");
    assert!(
        err.contains("`simulation.dx`")
            && err.contains("1.92")
            && err.contains("particles")
            && err.contains("2.000e7")
            && err.contains("SPH_THERMAL_MAX_PARTICLES"),
        "{err}"
    );
    assert!(err.contains(":10:"), "located at the dx line: {err}");
    // The FMU refuses it at fmi2Instantiate (NULL), naming the same estimate.
    let f = fmu_of(&text);
    unsafe { assert!(instantiate(&f).is_null()) };
    let res = f._dir.path().join("resources");
    assert!(instantiate_error(&text, &res).contains("particles"));
    // Past the memory budget (raised particle limit, a 1 MB byte limit): refused with both.
    let budget = "[limits]\nmax_particles = 1000000000\nmax_bytes = 1000000\n";
    let err = solver_of(&format!("{budget}{text}")).err().unwrap();
    assert!(
        err.contains("GiB") && err.contains("limits.max_bytes") && err.contains("1.0 MiB"),
        "{err}"
    );
    // A case raises its limits in [limits]; the estimate then passes and the fill goes on
    // (checked here on the estimate alone: building 1.9e8 particles is not the point).
    let raised = format!("[limits]\nmax_particles = 300000000\nmax_bytes = 1000000000000\n{text}");
    let case = case_of(&raised).unwrap();
    let e = sph_thermal::geometry::check_budget(&case).unwrap();
    assert!((1.9e8..1.95e8).contains(&e.particles), "{}", e.particles);
}

#[test]
fn a_domain_wider_than_the_lattice_can_index_is_refused_by_name() {
    for (lo, hi) in [(-1e308, 1e308), (-1e6, 1e6)] {
        let err = case_of(&small_case([lo, lo], [hi, hi], "")).err().unwrap();
        println!("{err}");
        assert!(
            err.contains("`domain.hi`") && err.contains("particle spacings along axis 0"),
            "{err}"
        );
        assert!(err.len() < 400, "no 300-digit numbers: {err}");
    }
}

#[test]
fn a_small_case_in_a_vast_domain_holds_memory_for_its_particles_only() {
    let snug = solver_of(&small_case([-0.004, 0.0], [0.012, 0.008], "")).unwrap();
    // 100 m x 100 m: 3.4e7 cells of 1.6 mm, of which about 50 are occupied.
    let mut vast = solver_of(&small_case([-50.0, -50.0], [50.0, 50.0], "")).unwrap();
    let n = vast.particles().len();
    assert_eq!(n, snug.particles().len());
    let (a, b) = (
        snug.bytes() as f64 / n as f64,
        vast.bytes() as f64 / n as f64,
    );
    println!("{n} particles: {a:.0} bytes each in a snug domain, {b:.0} in a 100 m one");
    assert!(b < 1.5 * a, "{b} against {a}");
    vast.advance_to(1.0).unwrap();
    let m = vast.monitors();
    assert!(m.first_non_finite().is_none());
    // As an FMU: instantiates, initialises and steps.
    let f = fmu_of(&small_case([-50.0, -50.0], [50.0, 50.0], ""));
    unsafe {
        let c = ready(&f, 0.0);
        assert_eq!(fmi2DoStep(c, 0.0, 0.5, 1), fmi2OK);
        fmi2FreeInstance(c);
    }
    // 3D: a 10 m box in a domain of +-1e6 m at dx = 1 m fills and runs.
    let text = "[simulation]\ndimension = 3\ndx = 1.0\nend_time = 1e6\nenergy_transport = true\n\
        [domain]\nlo = [-1e6, -1e6, -1e6]\nhi = [1e6, 1e6, 1e6]\n\
        [[phase]]\nname = \"rock\"\ntype = \"FLUID\"\nrho_0 = 2600.0\ntemp_0 = 300.0\nheat_cap = 800.0\nheat_cond = 2.5\n\
        [[region]]\nphase = \"rock\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [10.0, 10.0, 10.0]\n";
    let t = std::time::Instant::now();
    let mut s = solver_of(text).unwrap();
    s.advance_to(1e4).unwrap();
    println!(
        "3D box in a +-1e6 m domain: {} particles, {:.0} bytes each, {:.2} s",
        s.particles().len(),
        s.bytes() as f64 / s.particles().len() as f64,
        t.elapsed().as_secs_f64()
    );
    assert_eq!(s.particles().len(), 1000);
}

#[test]
fn material_values_outside_their_physical_ranges_are_refused_by_the_case() {
    for (key, value, what) in [
        ("heat_cond", "1e308", "W/m/K"),
        ("heat_cap", "1e-300", "J/kg/K"),
        ("temp_0", "1e308", "K"),
        ("rho_0", "-1.0", "kg/m^3"),
    ] {
        let text = emotor_with("name = \"oil\"", key, value);
        let err = case_of(&text).expect_err("refused");
        assert!(
            err.contains(&format!("`phase[0].{key}`")) && err.contains(what),
            "{err}"
        );
        assert!(err.len() < 300, "no 300-digit numbers: {err}");
    }
}

/// A case whose stable step is tiny: the winding made a conductor of 1e9 W/m/K (a step of
/// 7.8e-7 s, 1.3e7 substeps for each 10 s monitor interval).
fn tiny_step_case() -> String {
    emotor_with("name = \"winding\"", "heat_cond", "1e9")
}

#[test]
fn calls_that_would_never_return_are_refused_with_the_numbers() {
    // A step of 1e300 s from the C API and from FMI, without a stop time.
    let mut s = solver_of(EMOTOR).unwrap();
    let err = s.advance_to(1e300).unwrap_err().to_string();
    println!("{err}");
    assert!(
        err.contains("substeps") && err.contains("limits.max_substeps"),
        "{err}"
    );
    assert_eq!(s.time(), 0.0, "nothing advanced");
    assert_eq!(s.advance_to(1.0).unwrap(), 516, "still usable");
    let f = fmu_of(EMOTOR);
    unsafe {
        let c = ready(&f, 0.0);
        let before = reals(c);
        assert_eq!(fmi2DoStep(c, 0.0, 1e300, 1), fmi2Error);
        assert_eq!(reals(c), before, "a refused step changes nothing");
        assert_eq!(
            fmi2DoStep(c, 0.0, 1.0, 1),
            fmi2OK,
            "and the instance is usable"
        );
        fmi2FreeInstance(c);
    }
    // A case whose stable step needs more substeps per output interval than allowed is
    // refused by `check` and `run` before any output (run::plan).
    let text = tiny_step_case();
    let solver = solver_of(&text).unwrap();
    println!("tiny step: {:e} s", solver.dt_max());
    let err = sph_thermal::run::plan(&solver).unwrap_err().to_string();
    assert!(err.contains("substeps"), "{err}");
    // A step that is zero or subnormal (rho cp h^2 / k below the smallest normal double, at
    // dx = 1e-160 m) is refused at set-up, naming the phase.
    let text = small_case([0.0, 0.0], [1e-158, 1e-158], "")
        .replace("dx = 0.001", "dx = 1e-160")
        .replace(
            "lo = [0.0, 0.0]\nhi = [0.012, 0.008]",
            "lo = [0.0, 0.0]\nhi = [1e-158, 1e-158]",
        )
        .replace(
            "lo = [-0.004, 0.0]\nhi = [0.0, 0.008]",
            "lo = [0.0, 0.0]\nhi = [1e-159, 1e-158]",
        );
    let err = solver_of(&text).err().expect("refused");
    println!("{err}");
    assert!(
        err.contains("stable step") && err.contains("no run can advance"),
        "{err}"
    );
}

#[test]
fn fmi_inputs_and_parameters_are_checked_against_the_same_ranges() {
    let f = fmu_of(EMOTOR);
    unsafe {
        let c = instantiate(&f);
        for (vr, bad) in [
            (OIL_HEAT_COND, -1.0),
            (OIL_HEAT_COND, 1e308),
            (OIL_HEAT_COND, f64::NAN),
        ] {
            assert_eq!(fmi2SetReal(c, &vr, 1, &bad), fmi2Error, "{vr} = {bad}");
        }
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        for (vr, bad) in [
            (HOUSING_T, 1e308),
            (HOUSING_T, 0.0),
            (HOUSING_T, f64::INFINITY),
            (WINDING_Q_IN, 1e300),
            (WINDING_Q_IN, f64::NAN),
        ] {
            assert_eq!(fmi2SetReal(c, &vr, 1, &bad), fmi2Error, "{vr} = {bad}");
        }
        let (t, q) = (360.0, 50.0);
        assert_eq!(fmi2SetReal(c, &HOUSING_T, 1, &t), fmi2OK);
        assert_eq!(fmi2SetReal(c, &WINDING_Q_IN, 1, &q), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 10.0, 1), fmi2OK);
        assert!(reals(c).iter().all(|v| v.is_finite()));
        fmi2FreeInstance(c);
    }
    // The messages name the variable, the value and the range, in short numbers.
    let cb = callbacks();
    let res = tempfile::tempdir().unwrap();
    std::fs::write(res.path().join("case.toml"), EMOTOR).unwrap();
    let mut inst = Instance::new("t", &guid(EMOTOR), res.path(), Logger::new(&cb, "t", false))
        .map_err(|e| e.1)
        .unwrap();
    let err = inst.set_real(&[HOUSING_T], &[1e308]).unwrap_err().message;
    assert_eq!(
        err,
        "housing.T = 1e308 rejected: expected a value in (0, 100000] K"
    );
    let err = inst.set_real(&[99], &[1.0]).unwrap_err().message;
    assert!(err.contains("value references are 0 to 25"), "{err}");
}

#[test]
fn a_large_start_time_steps_as_from_zero_or_is_refused() {
    let f = fmu_of(EMOTOR);
    let steps = [0.37, 1.0, 2.5, 0.01, 7.0];
    let run = |start: f64| unsafe {
        let c = ready(&f, start);
        let q = 40.0;
        assert_eq!(fmi2SetReal(c, &WINDING_Q_IN, 1, &q), fmi2OK);
        let mut t = start;
        for h in steps {
            assert_eq!(fmi2DoStep(c, t, h, 1), fmi2OK);
            t += h;
        }
        let out = reals(c);
        fmi2FreeInstance(c);
        out
    };
    let (from_zero, from_1e6) = (run(0.0), run(1e6));
    // Bit for bit: the substeps are the same, whatever the absolute time.
    assert_eq!(from_zero, from_1e6);
    unsafe {
        // From 1e16 s, a 1 s step cannot be represented: refused, instance usable.
        let c = ready(&f, 1e16);
        assert_eq!(fmi2DoStep(c, 1e16, 1.0, 1), fmi2Error);
        assert_eq!(fmi2DoStep(c, 1e16, 1024.0, 1), fmi2OK);
        fmi2FreeInstance(c);
        // From 1e19 nothing below 2048 s can be: time never silently stops.
        let c = ready(&f, 1e19);
        assert_eq!(fmi2DoStep(c, 1e19, 1.0, 1), fmi2Error);
        fmi2FreeInstance(c);
    }
    // In a case file from 1e16 s, a run of 4096 s is representable, but not its 41 s
    // default monitor interval.
    let text = emotor_with("[simulation]", "end_time", "1.0000000000004096e16")
        .replace(
            "end_time = 1.0000000000004096e16",
            "start_time = 1e16\nend_time = 1.0000000000004096e16",
        )
        .replace("monitor_interval = 10.0\n", "")
        .replace("vtk_interval = 300.0\n", "");
    let err = case_of(&text).err().unwrap();
    assert!(
        err.contains("`output.monitor_interval`") && err.contains("cannot be resolved"),
        "{err}"
    );
}

#[test]
fn tampered_fmu_states_are_refused_and_leave_the_instance_as_it_was() {
    let f = fmu_of(EMOTOR);
    let g = guid(EMOTOR);
    unsafe {
        let c = ready(&f, 0.0);
        assert_eq!(fmi2DoStep(c, 0.0, 5.0, 1), fmi2OK);
        let bytes = serialized(c);
        assert_eq!(fmi2DoStep(c, 5.0, 5.0, 1), fmi2OK);
        let at_10 = reals(c);
        // Single-bit flips across the whole state: every one refused by the checksum.
        let mut refused = 0;
        for bit in (0..bytes.len() * 8).step_by(7) {
            let mut b = bytes.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            let (read, _) = load(c, &b);
            assert_eq!(read, fmi2Error, "bit {bit}");
            refused += 1;
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(load(c, &longer).0, fmi2Error);
        println!(
            "{refused} bit flips of a {}-byte state refused",
            bytes.len()
        );
        // Edited to values the setters refuse, with a valid checksum: each refused on set.
        let state = fmu_state::deserialize(&g, &bytes).unwrap();
        type Edit = Box<dyn Fn(&mut sph_thermal::fmi2::instance::FmuState)>;
        let edits: [(&str, Edit); 5] = [
            (
                "negative conductivity",
                Box::new(|s| s.materials[0].heat_cond = -0.13),
            ),
            (
                "zero heat capacity",
                Box::new(|s| s.materials[2].heat_cap = 0.0),
            ),
            (
                "a NaN particle temperature",
                Box::new(|s| s.solver.as_mut().unwrap().temp[3] = f64::NAN),
            ),
            (
                "a housing temperature of 1e308 K",
                Box::new(|s| s.inputs[HOUSING_T as usize] = 1e308),
            ),
            ("a time before the start", Box::new(|s| s.time = -1.0)),
        ];
        for (what, edit) in edits {
            let mut s = state.clone();
            edit(&mut s);
            let (read, set) = load(c, &fmu_state::serialize(&g, &s));
            assert_eq!((read, set), (fmi2OK, fmi2Error), "{what}");
            assert_eq!(reals(c), at_10, "{what}: the instance is as it was");
        }
        // The untouched state still restores, and the instance steps on from it.
        assert_eq!(load(c, &bytes), (fmi2OK, fmi2OK));
        assert_eq!(fmi2DoStep(c, 5.0, 5.0, 1), fmi2OK);
        assert_eq!(reals(c), at_10, "restored bit for bit");
        fmi2FreeInstance(c);
    }
}

#[test]
fn resource_locations_must_be_local_file_uris() {
    assert!(resource_dir("file:///tmp/x/resources").is_ok());
    for (bad, says) in [
        ("", "empty"),
        ("   ", "empty"),
        ("http://example.org/resources", "\"http\""),
        ("resources", "not a URI"),
    ] {
        let err = resource_dir(bad).unwrap_err();
        assert!(err.contains(says), "{bad:?}: {err}");
    }
    // Through fmi2Instantiate: NULL for each.
    let f = fmu_of(EMOTOR);
    let cb = callbacks();
    for bad in [c"", c"http://example.org/resources"] {
        let c = unsafe {
            fmi2Instantiate(
                c"x".as_ptr(),
                FMI2_CO_SIMULATION,
                f.guid.as_ptr(),
                bad.as_ptr(),
                &cb,
                0,
                0,
            )
        };
        assert!(c.is_null());
    }
}

#[test]
fn packaging_keeps_every_file_inside_the_fmu() {
    use std::io::Read;
    let dir = tempfile::tempdir().unwrap();
    let case_dir = dir.path().join("cases/a");
    std::fs::create_dir_all(&case_dir).unwrap();
    // Particles beside the case's folder, named by a climbing and by an absolute path.
    let csv = dir.path().join("cases/extra points.csv");
    std::fs::write(&csv, "x,y,phase\n0.0205,0.0005,winding\n").unwrap();
    let binary = dir.path().join("lib.so");
    std::fs::write(&binary, b"not really a library").unwrap();
    let case_path = case_dir.join("case.toml");
    let out = dir.path().join("a.fmu");
    for name in ["../extra points.csv".to_string(), csv.display().to_string()] {
        let text = EMOTOR.replace(
            "hi = [0.020, 0.008]\nperiodic",
            "hi = [0.021, 0.008]\nperiodic",
        ) + &format!("\n[[region]]\nshape = \"csv\"\nfile = {name:?}\n");
        std::fs::write(&case_path, &text).unwrap();
        sph_thermal::fmi2::package::write_fmu(&case_path, Some(&binary), &out).unwrap();
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&out).unwrap()).unwrap();
        let names: Vec<String> = zip.file_names().map(|n| n.unwrap().into_owned()).collect();
        println!("{name}: {names:?}");
        assert!(names
            .iter()
            .all(|n| sph_thermal::fmi2::package::entry_name_ok(n)));
        assert!(names.contains(&"resources/files/0_extra_points.csv".to_string()));
        let mut packed = String::new();
        zip.by_name("resources/case.toml")
            .unwrap()
            .read_to_string(&mut packed)
            .unwrap();
        assert!(
            packed.contains("file = \"files/0_extra_points.csv\""),
            "{packed}"
        );
        // Unzipped, it instantiates: the GUID matches its case and its files resolve.
        let unzipped = dir.path().join("unzipped");
        let _ = std::fs::remove_dir_all(&unzipped);
        zip.extract(&unzipped).unwrap();
        let res = unzipped.join("resources");
        let cb = callbacks();
        let inst = Instance::new("t", &guid(&packed), &res, Logger::new(&cb, "t", false));
        assert!(inst.is_ok(), "{:?}", inst.err().map(|e| e.1));
        // An FMU whose case names a file outside its resources is refused.
        let escaping = packed.replace("files/0_extra_points.csv", "../../cases/extra points.csv");
        std::fs::write(res.join("case.toml"), &escaping).unwrap();
        let err = instantiate_error(&escaping, &res);
        assert!(err.contains("own resources folder"), "{err}");
    }
    // -o naming the case itself, or a folder: refused, nothing written or left behind.
    let before = std::fs::read_to_string(&case_path).unwrap();
    let err = sph_thermal::fmi2::package::write_fmu(&case_path, Some(&binary), &case_path)
        .unwrap_err()
        .to_string();
    assert!(err.contains("input of the case"), "{err}");
    assert_eq!(std::fs::read_to_string(&case_path).unwrap(), before);
    let err = sph_thermal::fmi2::package::write_fmu(&case_path, Some(&binary), dir.path())
        .unwrap_err()
        .to_string();
    assert!(err.contains("is a folder"), "{err}");
    let stray: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
}

#[test]
fn output_schedules_and_folders_are_bounded() {
    let err = case_of(&emotor_with("[output]", "monitor_interval", "5e-324"))
        .err()
        .unwrap();
    assert!(
        err.contains("`output.monitor_interval`") && err.contains("5e-324 s cannot be resolved"),
        "{err}"
    );
    let err = case_of(&emotor_with("[output]", "monitor_interval", "1e-4"))
        .err()
        .unwrap();
    assert!(
        err.contains("`output.monitor_interval`")
            && err.contains("1.800e7 monitor rows")
            && err.contains("at most 1.000e6"),
        "{err}"
    );
    let err = case_of(&emotor_with("[output]", "vtk_interval", "1e-6"))
        .err()
        .unwrap();
    assert!(
        err.contains("1.800e9 VTK files") && err.contains("at most 10000"),
        "{err}"
    );
    for dir in ["/tmp/anywhere", "../../elsewhere"] {
        let err = case_of(&emotor_with("[output]", "directory", &format!("{dir:?}")))
            .err()
            .unwrap();
        assert!(err.contains("`output.directory`"), "{err}");
    }
}

#[test]
fn csv_particles_that_overlap_are_refused_with_their_lines() {
    let dir = tempfile::tempdir().unwrap();
    let base = small_case([-0.004, 0.0], [0.02, 0.008], "");
    let write = |rows: &str| {
        std::fs::write(dir.path().join("p.csv"), format!("x,y,phase\n{rows}")).unwrap();
        let text = format!("{base}\n[[region]]\nshape = \"csv\"\nfile = \"p.csv\"\n");
        let case = Case::from_toml(&text, "case.toml", dir.path()).unwrap();
        Solver::new(case).err().map(|e| e.to_string())
    };
    assert!(write("0.0155,0.0005,oil\n0.0165,0.0005,oil\n").is_none());
    let err = write("0.0155,0.0005,oil\n0.0165,0.0005,oil\n0.0155,0.0005,oil\n").unwrap();
    assert!(
        err.contains("line 4") && err.contains("from line 2") && err.contains("case.toml:"),
        "{err}"
    );
    let err = write("0.0005,0.0005,oil\n").unwrap();
    assert!(err.contains("a particle of region[0]"), "{err}");
}

#[test]
fn errors_found_after_validation_still_say_where() {
    // "<test>:LINE:COLUMN: `key`: ..." (not a TOML parse error, which has its own form).
    let located = |text: &str| {
        let err = solver_of(text).err().expect("refused");
        let mut parts = err.splitn(4, ':');
        assert_eq!(parts.next(), Some("<test>"), "{err}");
        assert!(parts.next().unwrap().parse::<u32>().is_ok(), "{err}");
        assert!(parts.next().unwrap().parse::<u32>().is_ok(), "{err}");
        err
    };
    // temp_init evaluation
    let t = small_case([-0.004, 0.0], [0.012, 0.008], "").replacen(
        "shape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.012, 0.008]\n",
        "shape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.012, 0.008]\ntemp_init = \"300 - 1e5 * x\"\n",
        1,
    );
    let err = located(&t);
    assert!(
        err.contains("`region[0].temp_init`") && err.contains("gives -50 K at"),
        "{err}"
    );
    // a region that yields no particles
    let t = small_case([-0.004, 0.0], [0.012, 0.008], "")
        + "[[region]]\nphase = \"oil\"\nshape = \"sphere\"\ncenter = [0.005, 0.004]\nradius = 0.0001\n";
    let err = located(&t);
    assert!(err.contains("yields no particles"), "{err}");
    // the speed of sound
    let t = "[simulation]\ndimension = 2\ndx = 0.01\nend_time = 1.0\nfluid_dynamics = true\n\
        gravity = [0.0, -9.81]\nsound_speed = 0.3\n[domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\n\
        [[phase]]\nname = \"water\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 4180.0\nheat_cond = 0.6\n\
        [[region]]\nphase = \"water\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [1.0, 0.5]\n";
    let err = located(t);
    assert!(
        err.contains("<test>:7:15") && err.contains("too low"),
        "{err}"
    );
    // a phase no region fills
    let t = small_case([-0.004, 0.0], [0.012, 0.008], "").replace(
        "[[region]]\nphase = \"wall\"",
        "[[region]]\nphase = \"oil\"",
    );
    let err = located(&t);
    assert!(err.contains("\"wall\" has no particles"), "{err}");
}

#[test]
fn an_expression_nested_forty_thousand_deep_is_a_clear_error() {
    let deep = format!("{}300{}", "(".repeat(40_000), ")".repeat(40_000));
    let text = small_case([-0.004, 0.0], [0.012, 0.008], "").replacen(
        "shape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.012, 0.008]\n",
        &format!("shape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.012, 0.008]\ntemp_init = \"{deep}\"\n"),
        1,
    );
    let err = case_of(&text).err().unwrap();
    assert!(
        err.contains("`region[0].temp_init`") && err.contains("bytes long"),
        "{err:.300}"
    );
    // A few thousand terms, instantiated on a small thread: refused, no stack overflow.
    let long = vec!["1"; 3000].join("+");
    let text = small_case([-0.004, 0.0], [0.012, 0.008], "").replacen(
        "shape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.012, 0.008]\n",
        &format!(
            "shape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.012, 0.008]\ntemp_init = \"300+{long}\"\n"
        ),
        1,
    );
    let err = std::thread::Builder::new()
        .stack_size(128 << 10)
        .spawn(move || case_of(&text).err())
        .unwrap()
        .join()
        .expect("no stack overflow")
        .unwrap();
    assert!(err.contains("bytes long"), "{err:.300}");
}

#[test]
fn the_c_api_refuses_a_step_that_would_never_end() {
    use sph_thermal::capi::*;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("case.toml");
    std::fs::write(&path, EMOTOR.replace("output/emotor_cooling", "out")).unwrap();
    let p = CString::new(path.display().to_string()).unwrap();
    unsafe {
        let s = sph_load(p.as_ptr());
        assert!(!s.is_null());
        assert_eq!(sph_advance_to(s, 1e300), SphStatus::SphError);
        let msg = std::ffi::CStr::from_ptr(sph_last_error())
            .to_string_lossy()
            .into_owned();
        assert!(msg.contains("substeps"), "{msg}");
        assert_eq!(sph_advance_to(s, 1.0), SphStatus::SphOk);
        assert_eq!(sph_time(s), 1.0);
        sph_free(s);
    }
}

#[test]
fn a_case_with_more_phases_than_particles_can_index_is_refused() {
    let mut text = small_case([-0.004, 0.0], [0.012, 0.008], "");
    for k in 0..1100 {
        text.push_str(&format!(
            "[[phase]]\nname = \"w{k}\"\ntype = \"WALL\"\nrho_0 = 1.0\ntemp_0 = 300.0\nheat_cap = 1.0\nheat_cond = 1.0\n"
        ));
    }
    let err = case_of(&text).err().unwrap();
    assert!(
        err.contains("1102 phases") && err.contains("at most 1024"),
        "{err}"
    );
}

#[test]
fn messages_read_as_english() {
    let mut s = solver_of(EMOTOR).unwrap();
    let err = s
        .set_wall_temperature("winding", 300.0)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("\"winding\" is an evolving wall phase"),
        "{err}"
    );
    let err = s
        .set_wall_temperature("oil", 300.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("\"oil\" is a FLUID phase"), "{err}");
}

#[test]
fn the_memory_estimate_matches_what_a_solver_holds() {
    // `check` and the budget read the estimate before anything is built: it must be close to
    // what the solver then holds, at rest (a stored pair list) and moving (no pair list; a
    // moving wall's kinematics on top). The benchmark measures the allocator's peak beside it
    // (README, Performance); here the solver's own count, within the 20 % the budget promises.
    for path in [
        "benches/cases/box_3d_1e5.toml",
        "benches/cases/dam_break_3d.toml",
        "examples/gear_splash.toml",
    ] {
        let case = Case::load(Path::new(path)).unwrap();
        let estimate = sph_thermal::geometry::estimate(&case).unwrap();
        let solver = Solver::new(case).unwrap();
        let held = solver.bytes() as f64 / solver.particles().len() as f64;
        let ratio = estimate.bytes_per_particle / held;
        println!(
            "{path}: estimate {:.0} B/particle, solver holds {held:.0} ({:+.1} %)",
            estimate.bytes_per_particle,
            100.0 * (ratio - 1.0)
        );
        assert!((ratio - 1.0).abs() < 0.2, "{path}: {ratio}");
    }
}
